"""The tuning loop: batches of trials, their flights on the campaign runner, told in trial order.

For each batch (trial numbers ``[b P, (b + 1) P)``, :mod:`sitl.tune.study`):

1. the batch's trials: those already in the study and not finished (a run
   stopped in the middle of the batch), then new ones asked of the sampler;
2. every trial's flights are the campaign's tasks with its parameters
   (:func:`sitl.campaign.task.make_tasks` with ``gains``); the flights already
   in the results store (``OUT/rows``, the campaign's
   :class:`~sitl.campaign.results.ResultStore`) are not flown again, the rest go
   to :func:`sitl.campaign.runner.run_campaign` (Dask, a local cluster or a
   scheduler, or a plain loop) all at once, so the batch's trials share the
   workers;
3. rows are handed to their trial as they come (:class:`sitl.tune.trials.TrialFlights`);
   a pruned trial's remaining flights are cancelled;
4. once every flight is in, the trials are told in number order: objectives,
   constraints, the partial values and the rows' keys as user attributes.

A ``KeyboardInterrupt`` (Ctrl-C, SIGTERM) leaves the batch's trials running
in the study and the finished rows in the store: the next run
(``--resume``) flies only what is missing and tells them. SIGINT and SIGTERM
are held while a trial is told (its attributes and its state), so a stop
lands between two trials, never inside one.
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading
import time
from dataclasses import dataclass, field

__all__ = ["run_study", "StudyRun", "trial_gains"]


@dataclass
class StudyRun:
    """Counts of one run of the loop."""

    told: list[int] = field(default_factory=list)  # trial numbers told in this run
    flown: int = 0  # flights flown in this run
    reused: int = 0  # flights found in the store
    elapsed: float = 0.0  # s


@contextlib.contextmanager
def _signals_held():
    """SIGINT and SIGTERM wait (pending) until the block ends (in the main thread; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    sigs = {signal.SIGINT, signal.SIGTERM}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def trial_gains(params: dict) -> dict[str, dict[str, float]]:
    """``{controller: {field: value}}`` from Optuna parameters named ``CONTROLLER.FIELD``."""
    out: dict[str, dict[str, float]] = {}
    for k, v in params.items():
        c, f = k.split(".", 1)
        out.setdefault(c, {})[f] = float(v)
    return out


def _line(tspec, n: int, values, cons, state: str, pruned_at, cases: int) -> str:
    obj = ", ".join(f"{o.name} {v:.4g}" for o, v in zip(tspec.objectives, values)) if values else ""
    con = ", ".join(f"{k.name} {v:.4g}" for k, v in zip(tspec.constraints, cons))
    what = {"PRUNED": f"pruned after {pruned_at} of {cases} cases", "FAIL": "failed"}.get(state, "")
    return f"trial {n:3d}: " + "; ".join(x for x in (what, obj, con) if x)


def _defaults_constraints(study, tspec) -> list[float]:
    """Trial 0's constraint values (NaN when it has none: ``max_vs_defaults`` then fails the bound)."""
    t0 = study.get_trials(deepcopy=False)[0]
    got = t0.user_attrs.get("constraint_values", {})
    return [float(got.get(k.name, math.nan)) for k in tspec.constraints]


def _batch_trials(study, tspec, n_total: int):
    """``(start, [(number, Trial or None)])`` of the next batch; ``None`` when the study has them all."""
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False)
    unfinished = [t.number for t in trials if t.state in (TrialState.RUNNING, TrialState.WAITING)]
    first = min(unfinished) if unfinished else len(trials)
    if not unfinished and first >= n_total:
        return None
    P = tspec.parallel
    b0 = (first // P) * P
    b1 = max(min(b0 + P, n_total), max(unfinished, default=first) + 1)
    return b0, [n for n in range(b0, b1)
                if n >= len(trials) or trials[n].state in (TrialState.RUNNING, TrialState.WAITING)]


def _ask(study, tspec, number: int):
    """Trial ``number``: the stored running one, or asked of a sampler seeded for it."""
    import optuna
    from optuna.trial import TrialState

    from sitl.tune.study import make_sampler

    trials = study.get_trials(deepcopy=False)
    if number < len(trials) and trials[number].state == TrialState.RUNNING:
        return optuna.trial.Trial(study, trials[number]._trial_id)
    study.sampler = make_sampler(tspec, number)
    trial = study.ask({p.key: p.distribution() for p in tspec.params})
    if trial.number != number:
        raise RuntimeError(f"asked for trial {number}, the study gave {trial.number}")
    return trial


def run_study(tspec, study, store, client=None, *, trials: int | None = None, say=print) -> StudyRun:
    """Run the study to ``trials`` (default the spec's) trials; rows go to ``store``."""
    from sitl.campaign.runner import run_campaign
    from sitl.campaign.task import make_tasks
    from sitl.tune.study import PriorTrials, make_pruner
    from sitl.tune.trials import TrialFlights

    n_total = tspec.trials if trials is None else trials
    run = StudyRun()
    t0 = time.perf_counter()
    pruner = make_pruner(tspec)
    objective = tspec.objectives[tspec.prune.objective]
    while (batch := _batch_trials(study, tspec, n_total)) is not None:
        b0, numbers = batch
        view = PriorTrials(study, b0, tspec.prune.objective)
        flights: dict[int, TrialFlights] = {}
        for n in numbers:
            trial = _ask(study, tspec, n)
            params = dict(trial.params)
            tasks = make_tasks(tspec.campaign, controllers=tspec.controllers, gains=trial_gains(params))
            exempt = tspec.start_from_defaults and n == 0  # the reference point is never cut short
            flights[n] = TrialFlights(n, params, tasks, objective, pruner, view, exempt)
        by_key: dict[str, list[TrialFlights]] = {}
        tasks: dict[str, dict] = {}
        for tr in flights.values():
            for t in tr.tasks:
                by_key.setdefault(t["key"], []).append(tr)
                tasks.setdefault(t["key"], t)
        have = store.keys() & set(tasks)
        if have:
            old = {r["key"]: r for r in store.table(sorted(have)).to_pylist()}
            for tr in flights.values():
                for k in tr.keys:
                    if k in old:
                        tr.add(old[k])
            run.reused += len(have)

        def unwanted(keys) -> list[str]:
            return [k for k in keys if all(tr.finished for tr in by_key[k])]

        def on_row(row: dict) -> list[str]:
            drop = []
            for tr in by_key.get(row["key"], ()):
                if tr.add(row):
                    drop += unwanted(tr.outstanding())
            return drop

        todo = [t for k, t in tasks.items() if k not in have and not all(tr.finished for tr in by_key[k])]
        say(f"trials {numbers[0]}-{numbers[-1]} of {n_total}: {len(todo)} flights to fly"
            + (f", {len(have)} already in the store" if have else ""))
        stats = run_campaign(todo, store, client, batch=tspec.campaign.batch,
                             flush_seconds=tspec.campaign.flush_seconds, progress=lambda s: None, on_row=on_row)
        run.flown += stats.done
        for n in sorted(flights):
            tr = flights[n]
            if not tr.finished:
                raise RuntimeError(f"trial {n}: {len(tr.outstanding())} flights never came back")
            rows = tr.prefix_rows() if tr.pruned_at is not None else tr.all_rows()
            values = [o.value(rows) for o in tspec.objectives]
            cons = [k.value(rows) for k in tspec.constraints]
            with _signals_held():
                state = _tell(study, tspec, tr, n, rows, values, cons)
            run.told.append(n)
            say(_line(tspec, n, values, cons, state.name, tr.pruned_at, tr.cases))
    run.elapsed = time.perf_counter() - t0
    return run


def _tell(study, tspec, tr, n: int, rows: list[dict], values: list[float], cons: list[float]):
    """Record trial ``n``'s attributes and tell its state; returns the state."""
    import optuna
    from optuna.trial import TrialState

    ref = cons if n == 0 else _defaults_constraints(study, tspec)
    violations = {name: v for k, c, r in zip(tspec.constraints, cons, ref)
                  for name, v in k.violations(c, r).items()}
    trial = optuna.trial.Trial(study, study.get_trials(deepcopy=False)[n]._trial_id)
    trial.set_user_attr("partial", {str(k): v for k, v in tr.partial.items()})
    trial.set_user_attr("keys", [r["key"] for r in rows])  # the rows its values come from
    trial.set_user_attr("objective_values", {o.name: v for o, v in zip(tspec.objectives, values)})
    trial.set_user_attr("constraint_values", {k.name: v for k, v in zip(tspec.constraints, cons)})
    trial.set_user_attr("constraints", list(violations.values()))
    for name, v in violations.items():
        trial.set_constraint(name, v)
    trial.set_user_attr("cases_flown", tr.prefix)
    errors = [r["reason"] for r in rows if str(r.get("reason", "")).startswith("error:")]
    if tr.pruned_at is not None:
        state = TrialState.PRUNED
        study.tell(n, state=state)
    elif errors or any(math.isnan(v) for v in values):
        state = TrialState.FAIL
        trial.set_user_attr("error", errors[0] if errors else "an objective is NaN")
        study.tell(n, state=state)
    else:
        state = TrialState.COMPLETE
        study.tell(n, values)
    return state
