"""sitl.tune.study: samplers seeded per trial number (the same parameters for the same stored trials,
whoever asks), the journal storage re-opened after the process that wrote it is gone."""

from __future__ import annotations

import tomllib

import optuna

from sitl.tune.spec import tune_spec_from_dict
from sitl.tune.study import JOURNAL, make_pruner, make_sampler, open_storage, open_study, trial_seed
from tests.tune_harness import TINY

T = tune_spec_from_dict(tomllib.loads(TINY), "tiny.toml")
SPACE = {p.key: p.distribution() for p in T.params}


def _ask(study, number):
    study.sampler = make_sampler(T, number)
    return study.ask(SPACE).params


def test_seeds():
    assert trial_seed(3, 5) == trial_seed(3, 5) != trial_seed(3, 6) != trial_seed(4, 5)


def test_same_stored_trials_same_next_parameters(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a, b = open_study(T, tmp_path / "a", resume=False), open_study(T, tmp_path / "b", resume=False)
    for s in (a, b):
        p0 = _ask(s, 0)
        assert p0 == T.defaults()  # trial 0: the gains in force (enqueued)
        s.tell(0, [0.2, 1.0])
    assert _ask(a, 1) == _ask(b, 1)
    assert _ask(a, 2) == _ask(b, 2)  # a running trial 1 on both (constant liar): still the same
    c = optuna.load_study(study_name=T.name, storage=open_storage(tmp_path / "a"))  # the journal, read back
    assert [t.params for t in c.trials] == [t.params for t in a.trials]
    assert (tmp_path / "a" / JOURNAL).stat().st_size > 0


def test_pruners():
    assert isinstance(make_pruner(T), optuna.pruners.MedianPruner)
    none = tune_spec_from_dict(tomllib.loads(TINY.replace('pruner = "median"', 'pruner = "none"')), "x")
    assert make_pruner(none) is None
