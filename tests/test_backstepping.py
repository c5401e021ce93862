"""Adaptive backstepping baseline (reconstruction of [19]) in closed loop with the plant."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controller.math import mrp
from controller.laws.backstepping import AdaptiveBackstepping, BacksteppingGains
from controller.params import param_table
from controller.trajectory import Hover, Spiral
from controller.model.vehicle import VehicleModel
from sitl.physics.disturbances import ConstantDisturbance, PaperDisturbance, compound_translational
from sitl.runtime.inprocess import fly_in_process
from sitl.physics.plant import Plant

MODEL = VehicleModel()
HOVER_POS = [0.0, 0.0, -5.0]  # m, NED


def _start_on(ref: np.ndarray, model: VehicleModel = MODEL) -> np.ndarray:
    x = np.zeros(16)
    x[0:6] = ref[0:6]
    x[12] = model.hover_thrust
    return x


def _paper_start(model: VehicleModel = MODEL) -> np.ndarray:
    x = np.zeros(16)
    x[0:3] = [2.0, 3.0, 5.0]  # m, Section VI: error [2, 3, 2] m from the spiral's start
    x[12] = model.hover_thrust
    return x


@pytest.fixture(scope="module")
def paper_flight():
    """Section VI: paper disturbance, m0 = 0.9 m, J0 = 0.9 J, 100 s from [2, 3, 5] m."""
    plant = Plant(MODEL, disturbance=PaperDisturbance(), ground=None, x0=_paper_start())
    return fly_in_process(plant, AdaptiveBackstepping(MODEL.scaled(0.9)), Spiral(), 100.0)


def test_params_are_prefixed_and_settable():
    names = [s.name for s in param_table(BacksteppingGains)]
    assert names and all(n.startswith("AB_") and len(n) <= 16 for n in names)
    assert len(set(names)) == len(names)
    c = AdaptiveBackstepping(MODEL)
    assert c.set_param("AB_GAMMA", 4.0) == 4.0
    assert c.gains.gamma == 4.0
    with pytest.raises(ValueError):
        c.set_param("AB_KP", -1.0)
    with pytest.raises(ValueError):
        AdaptiveBackstepping(MODEL, dataclasses.replace(BacksteppingGains(), lsat=0.0))


def test_hover_command_is_weight_and_level():
    c = AdaptiveBackstepping(MODEL)
    ref = Hover(HOVER_POS).sample(0.0)
    T, tau = c.update(0.0, _start_on(ref), ref)
    assert T == pytest.approx(MODEL.hover_thrust, rel=1e-12)
    assert np.allclose(tau, 0.0, atol=1e-12)
    d = c.diagnostics()
    assert np.allclose(d.sigma_d, 0.0, atol=1e-12)
    assert np.array_equal(d.dist_accel_ned, np.zeros(3))
    assert np.array_equal(d.dist_rot, np.zeros(3))


def test_thrust_sign_convention():
    """Below the reference (NED z larger) the law asks for more than the weight."""
    c = AdaptiveBackstepping(MODEL)
    ref = Hover(HOVER_POS).sample(0.0)
    x = _start_on(ref)
    x[2] += 0.1
    T, _ = c.update(0.0, x, ref)
    g = BacksteppingGains()
    s = 0.1 / math.sqrt(1.0 + 0.01 / g.lsat**2)
    assert T == pytest.approx(MODEL.hover_thrust + MODEL.mass * g.kp * s, rel=1e-9)


def test_hover_holds():
    plant = Plant(MODEL, ground=None, x0=_start_on(Hover(HOVER_POS).sample(0.0)))
    log = fly_in_process(plant, AdaptiveBackstepping(MODEL), Hover(HOVER_POS), 10.0)
    assert np.max(np.abs(log.pos_error)) < 1e-9
    assert np.allclose(log.thrust_d, MODEL.hover_thrust, rtol=1e-9)


def test_tracks_spiral_without_disturbance():
    sp = Spiral()
    plant = Plant(MODEL, ground=None, x0=_start_on(sp.sample(0.0)))
    log = fly_in_process(plant, AdaptiveBackstepping(MODEL), sp, 40.0)
    rms = log.rms(t_from=5.0)
    print("AB nominal spiral RMS t>=5 s:", rms)
    assert np.all(rms < 1e-3)


def test_constant_force_is_estimated_and_rejected():
    """The adaptive estimate converges to a constant force and the error to zero."""
    F = np.array([2.0, -1.0, 3.0])  # N, NED
    plant = Plant(MODEL, disturbance=ConstantDisturbance(F), ground=None, x0=_start_on(Hover(HOVER_POS).sample(0.0)))
    c = AdaptiveBackstepping(MODEL)
    log = fly_in_process(plant, c, Hover(HOVER_POS), 60.0)
    assert np.allclose(c.force_estimate_ned, F, atol=1e-3)
    assert np.allclose(log.dist_accel_ned[-1], F / MODEL.mass, atol=1e-3 / MODEL.mass)
    assert np.all(np.abs(log.pos_error[-1]) < 1e-4)
    c.reset(log.t[-1], log.x[-1])
    assert np.array_equal(c.force_estimate_ned, np.zeros(3))


def test_projection_bounds_the_estimate():
    F = np.array([2.0, -1.0, 3.0])  # N: |F| = 3.7 N, above the bound
    gains = dataclasses.replace(BacksteppingGains(), bmax=1.0)
    plant = Plant(MODEL, disturbance=ConstantDisturbance(F), ground=None, x0=_start_on(Hover(HOVER_POS).sample(0.0)))
    log = fly_in_process(plant, AdaptiveBackstepping(MODEL, gains), Hover(HOVER_POS), 20.0)
    nb = np.linalg.norm(log.dist_accel_ned * MODEL.mass, axis=1)
    assert np.max(nb) <= 1.0 + 1e-12
    assert nb[-1] > 0.99  # pinned at the bound
    assert np.all(np.isfinite(log.x))
    assert np.linalg.norm(log.pos_error[-1]) > 0.05  # the rest is not rejected


def test_large_initial_error_converges():
    """The paper's [2, 3, 2] m initial error, no disturbance, exact model: no NaN, converges."""
    plant = Plant(MODEL, ground=None, x0=_paper_start())
    log = fly_in_process(plant, AdaptiveBackstepping(MODEL), Spiral(), 50.0)
    assert np.all(np.isfinite(log.x))
    err = np.linalg.norm(log.pos_error, axis=1)
    assert err[0] == pytest.approx(math.sqrt(17.0))
    assert np.max(err[log.t >= 45.0]) < 1e-3
    assert np.all(np.diff(err[log.t >= 20.0][::500]) < 0)  # monotone decay after the transient
    tilt = [math.degrees(math.acos(min(1.0, mrp.body_to_earth(s)[2, 2]))) for s in log.x[::50, 6:9]]
    assert max(tilt) < 30.0


def test_paper_disturbance_bounded(paper_flight):
    log = paper_flight
    assert np.all(np.isfinite(log.x))
    whole = log.rms()
    after = log.rms(t_from=10.0)
    print("AB paper scenario m0=0.9m RMS whole:", whole, " t>=10 s:", after)
    # measured: whole ~ [0.306, 0.458, 0.365], t>=10 s ~ [0.048, 0.060, 0.086] m
    assert np.all(after < [0.08, 0.10, 0.12])
    assert np.max(np.abs(log.pos_error[log.t >= 10.0])) < 0.3


def test_estimate_captures_the_constant_part_of_the_compound_disturbance(paper_flight):
    """With m0 = 0.9 m the mass error is a ~constant 1.1 m/s^2 upward demand; b_hat / m0 finds it."""
    log = paper_flight
    sel = log.t >= 10.0
    d1 = PaperDisturbance().evaluate_many(log.t)[:, 0:3]
    true = compound_translational(log.x, d1, MODEL.mass, 0.9 * MODEL.mass)
    mean_est = log.dist_accel_ned[sel].mean(axis=0)
    mean_true = true[sel].mean(axis=0)
    assert mean_true[2] > 0.8
    assert np.allclose(mean_est, mean_true, atol=0.15), (mean_est, mean_true)


def test_deterministic():
    def run():
        plant = Plant(MODEL, disturbance=PaperDisturbance(), ground=None, x0=_paper_start())
        return fly_in_process(plant, AdaptiveBackstepping(MODEL.scaled(0.9)), Spiral(), 3.0)

    a, b = run(), run()
    assert np.array_equal(a.x, b.x)
    assert np.array_equal(a.dist_accel_ned, b.dist_accel_ned)
