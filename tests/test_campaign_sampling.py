"""sitl.campaign.sampling: distributions by inverse CDF, the three designs, same seed same table."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.campaign.sampling import parse_distribution, sample, unit_design


def test_distributions_map_the_unit_interval():
    u = np.linspace(0.0, 0.999999, 101)
    uni = parse_distribution({"dist": "uniform", "low": 0.7, "high": 1.3}).ppf(u)
    assert uni[0] == 0.7 and uni.max() < 1.3 and np.all(np.diff(uni) > 0)
    log = parse_distribution({"dist": "loguniform", "low": 0.5, "high": 2.0}).ppf(np.array([0.0, 0.5]))
    np.testing.assert_allclose(log, [0.5, 1.0])
    ch = parse_distribution({"dist": "choice", "values": [0.9, 1.0, 1.1]}).ppf(np.array([0.0, 0.34, 0.99999]))
    assert ch.tolist() == [0.9, 1.0, 1.1]
    nrm = parse_distribution({"dist": "normal", "mean": 0.0, "std": 1.0}).ppf(np.array([0.5, 0.975]))
    np.testing.assert_allclose(nrm, [0.0, 1.959963984540054])
    tr = parse_distribution({"dist": "normal", "mean": 0.0, "std": 1.0, "low": -1.0, "high": 1.0}).ppf(u)
    assert tr.min() >= -1.0 and tr.max() <= 1.0 and abs(np.median(tr)) < 0.02
    fixed = parse_distribution(2.5)
    assert fixed.fixed and fixed.ppf(np.zeros(3)).tolist() == [2.5] * 3 and fixed.bounds() == (2.5, 2.5)


@pytest.mark.parametrize("design", ["random", "lhs", "sobol"])
def test_same_seed_same_values_and_the_prefix_is_stable(design):
    a = unit_design(design, 40, 5, seed=7)
    assert a.shape == (40, 5) and np.all((a >= 0) & (a < 1))
    assert np.array_equal(a, unit_design(design, 40, 5, seed=7))
    assert not np.array_equal(a, unit_design(design, 40, 5, seed=8))
    assert unit_design(design, 3, 0, seed=1).shape == (3, 0)


def test_latin_hypercube_puts_one_case_in_each_stratum():
    n = 25
    a = unit_design("lhs", n, 4, seed=3)
    for j in range(4):
        assert sorted(np.floor(a[:, j] * n).astype(int).tolist()) == list(range(n))


def test_sample_skips_fixed_inputs_in_the_design():
    inputs = {"m0_ratio": parse_distribution({"dist": "uniform", "low": 0.7, "high": 1.3}),
              "wind_n": parse_distribution(1.0),
              "dist_scale": parse_distribution({"dist": "uniform", "low": 0.0, "high": 2.0})}
    v = sample(inputs, "lhs", 10, seed=5)
    u = unit_design("lhs", 10, 2, seed=5)  # two sampled columns, in spec order
    np.testing.assert_array_equal(v["m0_ratio"], 0.7 + u[:, 0] * (1.3 - 0.7))
    np.testing.assert_array_equal(v["dist_scale"], u[:, 1] * 2.0)
    assert v["wind_n"].tolist() == [1.0] * 10
    assert list(v) == list(inputs)
    assert all(math.isfinite(x) for col in v.values() for x in col)
