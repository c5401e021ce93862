"""sitl.tune.outputs: the feasible Pareto front and the chosen trial."""

from __future__ import annotations

import math
import tomllib

from sitl.tune.outputs import choose, pareto_mask
from sitl.tune.spec import tune_spec_from_dict
from tests.tune_harness import TINY

T = tune_spec_from_dict(tomllib.loads(TINY), "tiny.toml")  # objectives p50_rms_w, mean_torque_rate_rms_w


def _rec(n, a, b, feasible=True):
    return {"number": n, "p50_rms_w": a, "mean_torque_rate_rms_w": b, "feasible": feasible}


def test_front_of_feasible_trials():
    recs = [_rec(0, 1.0, 1.0), _rec(1, 0.5, 2.0), _rec(2, 2.0, 0.5), _rec(3, 1.5, 1.5), _rec(4, 0.1, 0.1, False),
            _rec(5, math.inf, 0.2), _rec(6, 0.5, 2.0)]
    m = pareto_mask(recs, T)
    assert m.tolist() == [True, True, True, False, False, False, True]  # 3 dominated; 4 infeasible; 5 not finite
    for r, k in zip(recs, m):
        r["pareto"] = bool(k)
    assert choose(recs, T)["number"] == 1  # best p50_rms_w on the front, the lower number on a tie


def test_nothing_feasible():
    recs = [_rec(0, 1.0, 1.0, False)]
    recs[0]["pareto"] = bool(pareto_mask(recs, T)[0])
    assert choose(recs, T) is None
