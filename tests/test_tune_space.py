"""sitl.tune.space: a searched parameter's bounds and scale come from its declaration; a spec narrows, never
widens."""

from __future__ import annotations

import pytest

from controller.laws.backstepping import BacksteppingGains
from controller.laws.se3 import SE3Gains
from controller.laws.wang_su import WangSuGains
from controller.params import param, param_table
from sitl.tune.space import declared, param_from_entry


def test_declared_bounds_and_scale():
    specs = declared(WangSuGains)
    p = param_from_entry("wang_su_repaired", "w0_z", {}, specs, 10.0)
    assert (p.low, p.high, p.log, p.unit, p.name, p.key) == (0.5, 200.0, True, "rad/s", "WS_W0_Z",
                                                            "wang_su_repaired.w0_z")
    d = p.distribution()
    assert (d.low, d.high, d.log) == (0.5, 200.0, True)
    q = param_from_entry("se3", "kx", {"high": 40.0}, declared(SE3Gains), 16.0)
    assert (q.low, q.high, q.log) == (0.0, 40.0, False)  # kx may be 0: linear


def test_narrowing_and_scale_choice():
    specs = declared(WangSuGains)
    p = param_from_entry("c", "k2", {"low": 1.0, "high": 9.0, "log": False}, specs, 3.5)
    assert (p.low, p.high, p.log) == (1.0, 9.0, False)


@pytest.mark.parametrize("entry,text", [
    ({"high": 60.0}, "outside its declared bounds [0.01, 50]"),
    ({"low": 0.0}, "outside its declared bounds"),
    ({"low": 5.0, "high": 2.0}, "low must be below high"),
    ({"low": "1"}, "expected a finite number"),
    ({"log": 1}, "log: true or false"),
    ({"step": 1}, "unknown key 'step'"),
    (3.0, "a table"),
])
def test_refused_entries(entry, text):
    with pytest.raises(ValueError, match=text.replace("[", r"\[").replace("]", r"\]")):
        param_from_entry("c", "k2", entry, declared(WangSuGains), 3.5)


def test_every_controller_parameter_declares_bounds_and_a_usable_scale():
    for cls in (WangSuGains, SE3Gains, BacksteppingGains):
        for p in param_table(cls):
            assert p.lo < p.hi and (not p.log or p.lo > 0), p


def test_a_log_scale_needs_a_positive_declared_bound():
    with pytest.raises(ValueError, match="log scale needs a positive lower bound"):
        param(1.0, "X_GAIN", 0.0, 10.0, log=True)
