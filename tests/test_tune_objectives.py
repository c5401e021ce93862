"""sitl.tune.objectives: statistics over a trial's flights, NaN (a diverged flight) as the worst value,
constraint values in Optuna's convention (<= 0 met)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.tune.objectives import COLUMNS, Constraint, Objective, check_stat, statistic


def test_percentiles_mean_max_and_count():
    v = [0.1, 0.2, 0.3, 0.4, math.nan]
    assert statistic(v[:4], "p50") == pytest.approx(0.25)
    assert statistic(v[:4], "p95") == pytest.approx(np.percentile(v[:4], 95))
    assert statistic(v, "count") == 4.0  # finite ones: a ground strike time is NaN when none
    assert statistic(v, "max") == math.inf and statistic(v, "p50") == 0.3  # NaN sorts last
    assert statistic(v, "min", worst=-math.inf) == -math.inf


def test_check_stat():
    assert check_stat("median") == "p50" and check_stat("p95") == "p95" and check_stat("p99.5") == "p99.5"
    for bad in ("p101", "avg", "q50", ""):
        with pytest.raises(ValueError, match="unknown statistic"):
            check_stat(bad)


def test_objective_names_and_directions():
    rows = [{"rms_w": 0.1}, {"rms_w": math.nan}]
    assert Objective("rms_w", "p50", "minimize").name == "p50_rms_w"
    assert Objective("rms_w", "max", "minimize").value(rows) == math.inf
    assert Objective("rms_w", "max", "maximize").value(rows) == 0.1  # NaN is the worst: -inf when maximised


def test_constraint_values():
    c = Constraint("torque_rate_rms_w", "p50", max=2.0, min=None, max_vs_defaults=1.0)
    v = c.violations(1.5, defaults=1.2)
    assert v == {"p50_torque_rate_rms_w.max": pytest.approx(-0.5),
                 "p50_torque_rate_rms_w.max_vs_defaults": pytest.approx(0.3)}
    assert c.violations(math.inf, 1.0)["p50_torque_rate_rms_w.max"] == 1e12  # finite for the sampler
    assert c.violations(1.0, math.nan)["p50_torque_rate_rms_w.max_vs_defaults"] == 1e12  # no reference: unmet
    assert Constraint("max_tilt_deg", "max", None, 5.0).violations(7.0) == {"max_max_tilt_deg.min": -2.0}


def test_columns_are_the_campaign_metrics():
    from sitl.campaign.metrics import METRICS

    assert set(METRICS) < set(COLUMNS) and "torque_rate_rms_w" in COLUMNS and "passed" in COLUMNS
