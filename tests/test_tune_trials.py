"""sitl.tune.trials: a trial's partial values and its pruning decision do not depend on the order its
flights finish in (Hypothesis over permutations, a real Optuna MedianPruner on a real study)."""

from __future__ import annotations

import math

import optuna
from hypothesis import given, settings, strategies as st

from sitl.tune.objectives import Objective
from sitl.tune.study import PriorTrials
from sitl.tune.trials import TrialFlights

OBJ = Objective("rms_w", "mean", "minimize")
N_CASES = 6


def _study():
    """Three earlier trials told with their partial values (mean error 0.10 at every case count)."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    s = optuna.create_study(directions=["minimize"])
    for _ in range(3):
        t = s.ask({"x": optuna.distributions.FloatDistribution(0, 1)})
        t.set_user_attr("partial", {str(k): 0.10 for k in range(1, N_CASES + 1)})
        s.tell(t, 0.10)
    s.ask({"x": optuna.distributions.FloatDistribution(0, 1)})  # the trial judged: number 3
    return s


def _tasks():
    return [{"key": f"k{c}", "case": c} for c in range(N_CASES)]


def _rows(errors):
    return [{"key": f"k{c}", "rms_w": e} for c, e in enumerate(errors)]


def _fly(order, errors):
    s = _study()
    tr = TrialFlights(3, {}, _tasks(), OBJ, optuna.pruners.MedianPruner(n_startup_trials=1, n_warmup_steps=2),
                      PriorTrials(s, 3, 0))
    rows = _rows(errors)
    for i in order:
        if tr.add(rows[i]):
            break
    return tr


@settings(derandomize=True, max_examples=40, deadline=None)
@given(st.permutations(range(N_CASES)))
def test_decision_does_not_depend_on_the_order(order):
    errors = [0.2, 0.3, 0.3, 0.2, 0.05, 0.05]  # worse than the others' 0.10 over its first cases
    ref = _fly(range(N_CASES), errors)
    got = _fly(order, errors)
    assert ref.pruned_at == 2  # judged from the second case on (n_warmup_steps): mean 0.25 > 0.10
    assert got.pruned_at == ref.pruned_at and got.partial == ref.partial  # judged case by case, in case order


def test_a_good_trial_is_not_pruned_and_the_reference_trial_never():
    tr = _fly(range(N_CASES), [0.05] * N_CASES)
    assert tr.pruned_at is None and tr.finished and math.isclose(tr.partial[N_CASES], 0.05)
    s = _study()
    ex = TrialFlights(3, {}, _tasks(), OBJ, optuna.pruners.MedianPruner(n_startup_trials=1, n_warmup_steps=0),
                      PriorTrials(s, 3, 0), exempt=True)
    for r in _rows([1.0] * N_CASES):
        assert not ex.add(r)
    assert ex.finished and ex.pruned_at is None


def test_the_pruner_sees_earlier_batches_only():
    s = _study()
    view = PriorTrials(s, 2, 0)
    assert [t.number for t in view.get_trials()] == [0, 1]
    assert view.get_trials()[0].intermediate_values == {k: 0.10 for k in range(1, N_CASES + 1)}
    assert math.isclose(view.get_trials()[0].values[0], 0.10)


def test_successive_halving_judges_through_the_view():
    """Optuna's successive halving keeps its rungs on the trials (through the view's storage) and cuts a
    trial worse than the earlier ones at its first rung."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    s = optuna.create_study(directions=["minimize"])
    sha = optuna.pruners.SuccessiveHalvingPruner(min_resource=1, reduction_factor=2)
    space = {"x": optuna.distributions.FloatDistribution(0, 1)}
    for n, err in enumerate((0.10, 0.10, 0.10)):
        s.ask(space)
        tr = TrialFlights(n, {}, _tasks(), OBJ, sha, PriorTrials(s, n, 0))
        assert not any(tr.add(r) for r in _rows([err] * N_CASES))
        optuna.trial.Trial(s, s.trials[n]._trial_id).set_user_attr("partial", {str(k): v for k, v in tr.partial.items()})
        s.tell(n, err)
    assert any(k.startswith("completed_rung") for k in s.trials[0].system_attrs)
    s.ask(space)
    bad = TrialFlights(3, {}, _tasks(), OBJ, sha, PriorTrials(s, 3, 0))
    assert any(bad.add(r) for r in _rows([0.5] * N_CASES)) and bad.pruned_at == 1
