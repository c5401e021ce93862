"""The Optuna study of a tune spec: a journal that survives a kill, samplers seeded per trial, pruners.

**Storage**: ``OUT/study.journal``, Optuna's ``JournalStorage`` on a
``JournalFileBackend`` (an append-only log: a kill loses at most the line
being written). The study is named after the spec and carries the spec's
digest (:meth:`sitl.tune.spec.TuneSpec.digest`): resuming with another spec
is refused.

**The same trials whatever runs them**: the sampler is built again before
every ``ask``, seeded from the spec's seed and the number of the trial it
draws, so a trial's parameters are a function of the study's stored trials
and its own number, not of the order flights finished in, of which executor
ran them, or of a restart in between. Trials are asked in batches of
``parallel`` (trial numbers ``[b P, (b + 1) P)``) and told in number order
once every flight of the batch is in.

**Pruning**: Optuna's pruners (``MedianPruner``, ``PercentilePruner``,
``SuccessiveHalvingPruner``) judge a trial on the partial value of one
objective over its first ``k`` cases (:class:`sitl.tune.trials.TrialFlights`)
against the trials of the earlier batches only (:class:`PriorTrials`), so a
decision does not depend on which trials of the same batch happened to
finish first. The partial values are kept as the trial's user attribute
``partial`` (Optuna's ``Trial.report`` is single-objective only).
"""

from __future__ import annotations

import copy
import warnings
from pathlib import Path

import numpy as np

__all__ = ["JOURNAL", "open_storage", "open_study", "make_sampler", "trial_seed", "make_pruner", "PriorTrials",
           "StudyMismatch", "partial_values"]

JOURNAL = "study.journal"


class StudyMismatch(RuntimeError):
    """The output folder's study is another spec's."""


def open_storage(out: Path):
    import optuna
    from optuna.storages.journal import JournalFileBackend, JournalFileOpenLock

    path = str(Path(out) / JOURNAL)
    return optuna.storages.JournalStorage(JournalFileBackend(path, lock_obj=JournalFileOpenLock(path)))


def trial_seed(seed: int, number: int) -> int:
    """The sampler's seed for the ask that draws trial ``number``."""
    return int(np.random.SeedSequence([seed, number, 0x7475]).generate_state(1)[0])


def make_sampler(tspec, number: int):
    """The sampler of ``tspec`` for drawing trial ``number`` (module docstring)."""
    import optuna

    seed = trial_seed(tspec.seed, number)
    with warnings.catch_warnings():  # the constraints reach the sampler through Trial.set_constraint
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        if tspec.sampler == "random":
            return optuna.samplers.RandomSampler(seed=seed)
        if tspec.sampler == "nsgaii":
            return optuna.samplers.NSGAIISampler(population_size=tspec.population, seed=seed)
        return optuna.samplers.TPESampler(n_startup_trials=tspec.startup_trials, multivariate=True, seed=seed)


def make_pruner(tspec):
    """Optuna's pruner of ``[tune.prune]`` (None: no pruning)."""
    import optuna

    p = tspec.prune
    if p.pruner == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=p.startup_trials, n_warmup_steps=p.warmup_cases)
    if p.pruner == "percentile":
        return optuna.pruners.PercentilePruner(p.percentile, n_startup_trials=p.startup_trials,
                                               n_warmup_steps=p.warmup_cases)
    if p.pruner == "successive_halving":
        return optuna.pruners.SuccessiveHalvingPruner(min_resource=p.min_cases, reduction_factor=p.reduction_factor)
    return None


def open_study(tspec, out: Path, resume: bool):
    """The study in ``out`` (created when absent); :class:`StudyMismatch` when it is another spec's, or when
    it exists and ``resume`` is false."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = open_storage(out)
    names = [s.study_name for s in optuna.get_all_study_summaries(storage, include_best_trial=False)]
    if tspec.name in names:
        study = optuna.load_study(study_name=tspec.name, storage=storage, sampler=make_sampler(tspec, 0))
        have = study.user_attrs.get("spec_digest")
        if have != tspec.digest():
            raise StudyMismatch(f"{out} holds study {tspec.name!r} of another spec (digest {have}, this one "
                                f"{tspec.digest()}): give another --output")
        if not resume:
            raise StudyMismatch(f"{out} already holds study {tspec.name!r} ({len(study.trials)} trials): "
                                "--resume to go on with it, or give another --output")
        return study
    study = optuna.create_study(study_name=tspec.name, storage=storage, sampler=make_sampler(tspec, 0),
                                directions=[o.direction for o in tspec.objectives])
    study.set_user_attr("spec_digest", tspec.digest())
    study.set_user_attr("objectives", [o.name for o in tspec.objectives])
    if tspec.start_from_defaults:
        study.enqueue_trial(tspec.defaults())
    return study


def partial_values(trial) -> dict[int, float]:
    """A trial's stored partial values ``{cases: value}``."""
    return {int(k): float(v) for k, v in trial.user_attrs.get("partial", {}).items()}


class PriorTrials:
    """The study as a pruner sees it while judging a trial of the batch starting at ``before``: the trials
    numbered below ``before``, with their partial values as intermediate values, one objective."""

    def __init__(self, study, before: int, objective: int) -> None:
        self._study, self._before, self._objective = study, before, objective

    @property
    def direction(self):
        return self._study.directions[self._objective]

    @property
    def directions(self):
        return [self.direction]

    def get_trials(self, deepcopy: bool = True, states=None):
        out = []
        for t in self._study.get_trials(deepcopy=False, states=states):
            if t.number >= self._before:
                continue
            out.append(self.frozen(t))
        return out

    def get_trials_of_number(self, number: int):
        """The stored trial ``number`` (as a one-element list, empty when absent)."""
        return [t for t in self._study.get_trials(deepcopy=False) if t.number == number]

    def frozen(self, t, partial: dict[int, float] | None = None):
        """A copy of trial ``t`` with its partial values (or ``partial``) as intermediate values."""
        f = copy.copy(t)
        f.intermediate_values = dict(partial_values(t) if partial is None else partial)
        return f

    def __getattr__(self, name):  # the storage and ids a pruner (successive halving) writes to
        return getattr(self._study, name)
