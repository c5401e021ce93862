"""Geometric SE(3) tracking (Lee 2010) in closed loop with the plant, and its flatness terms."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controller.math import mrp
from controller.params import param_table
from controller.laws.se3 import GeometricSE3, SE3Gains
from controller.trajectory import Hover, Spiral
from controller.trajectory.base import Trajectory
from controller.model.vehicle import VehicleModel
from sitl.physics.disturbances import ConstantDisturbance, PaperDisturbance
from sitl.runtime.inprocess import fly_in_process
from sitl.physics.plant import Plant

MODEL = VehicleModel()
PAPER_X0 = np.array([2.0, 3.0, 5.0])  # m, Section VI initial position (error [2, 3, 2] m)


def _start_on(ref: np.ndarray, model: VehicleModel = MODEL) -> np.ndarray:
    x = np.zeros(16)
    x[0:6] = ref[0:6]
    x[12] = model.hover_thrust
    return x


def _paper_start(model: VehicleModel = MODEL) -> np.ndarray:
    x = np.zeros(16)
    x[0:3] = PAPER_X0
    x[12] = model.hover_thrust
    return x


class _YawingSpiral(Trajectory):
    """The paper's spiral with a heading that turns: exercises the yaw terms of R_d."""

    def __init__(self) -> None:
        self._s = Spiral()

    def sample(self, t: float) -> np.ndarray:
        r = self._s.sample(t)
        r[15] = 0.4 * math.sin(0.7 * t)
        r[16] = 0.4 * 0.7 * math.cos(0.7 * t)
        r[17] = -0.4 * 0.49 * math.sin(0.7 * t)
        return r


@pytest.fixture(scope="module")
def paper_flight():
    """Section VI: paper disturbance, m0 = 0.9 m, J0 = 0.9 J, 100 s from [2, 3, 5] m."""
    plant = Plant(MODEL, disturbance=PaperDisturbance(), ground=None, x0=_paper_start())
    return fly_in_process(plant, GeometricSE3(MODEL.scaled(0.9)), Spiral(), 100.0)


def test_params_are_prefixed_and_settable():
    specs = param_table(SE3Gains)
    assert {s.name for s in specs} == {"SE3_KX", "SE3_KV", "SE3_KR", "SE3_KW", "SE3_VMAX", "SE3_AMAX"}
    c = GeometricSE3(MODEL)
    assert dict(c.params())["SE3_KX"] == 16.0
    assert c.set_param("SE3_KR", 5.0) == 5.0
    assert c.gains.kR == 5.0
    with pytest.raises(ValueError):
        c.set_param("SE3_KV", -1.0)
    with pytest.raises(KeyError):
        c.set_param("WS_K1", 1.0)


def test_default_attitude_gains_are_lee_scaled_by_inertia():
    g = SE3Gains()
    ratio = sum(MODEL.inertia_diag) / (0.0820 + 0.0845 + 0.1377)
    assert g.kR == pytest.approx(8.81 * ratio, abs=0.005)
    assert g.kW == pytest.approx(2.54 * ratio, abs=0.005)


def test_hover_command_is_weight_and_level():
    c = GeometricSE3(MODEL)
    ref = Hover([1.0, -2.0, -5.0]).sample(0.0)
    x = _start_on(ref)
    T, tau = c.update(0.0, x, ref)
    assert T == pytest.approx(MODEL.hover_thrust, rel=1e-12)
    assert np.allclose(tau, 0.0, atol=1e-12)
    d = c.diagnostics()
    assert np.allclose(d.sigma_d, 0.0, atol=1e-12)
    assert np.array_equal(d.dist_accel_ned, np.zeros(3))  # no observer in Lee's law
    assert np.array_equal(d.dist_rot, np.zeros(3))


def test_thrust_sign_convention():
    """Below the reference (NED z larger) the law asks for more than the weight."""
    c = GeometricSE3(MODEL)
    ref = Hover([0.0, 0.0, -5.0]).sample(0.0)
    x = _start_on(ref)
    x[2] += 0.1  # 10 cm too low
    T, _ = c.update(0.0, x, ref)
    assert T == pytest.approx(MODEL.hover_thrust + MODEL.mass * 16.0 * 0.1, rel=1e-9)


def test_hover_holds():
    ref_pos = [0.0, 0.0, -5.0]
    plant = Plant(MODEL, ground=None, x0=_start_on(Hover(ref_pos).sample(0.0)))
    log = fly_in_process(plant, GeometricSE3(MODEL), Hover(ref_pos), 10.0)
    assert np.max(np.abs(log.pos_error)) < 1e-9
    assert np.allclose(log.thrust_d, MODEL.hover_thrust, rtol=1e-9)


def test_hover_recovers_from_offset_and_tilt():
    ref_pos = [0.0, 0.0, -5.0]
    x0 = _start_on(Hover(ref_pos).sample(0.0))
    x0[0:3] += [0.5, -0.4, 0.3]
    x0[6:9] = mrp.from_dcm(mrp.body_to_earth(np.array([0.1, -0.15, 0.3])))
    plant = Plant(MODEL, ground=None, x0=x0)
    log = fly_in_process(plant, GeometricSE3(MODEL), Hover(ref_pos), 10.0)
    assert np.all(np.abs(log.pos_error[-1]) < 1e-3)
    assert np.all(np.abs(log.x[-1, 9:12]) < 1e-3)


def test_tracks_spiral_without_disturbance():
    sp = Spiral()
    plant = Plant(MODEL, ground=None, x0=_start_on(sp.sample(0.0)))
    log = fly_in_process(plant, GeometricSE3(MODEL), sp, 40.0)
    rms = log.rms(t_from=5.0)
    print("SE3 nominal spiral RMS t>=5 s:", rms)
    assert np.all(rms < 1e-3)


def test_large_initial_error_converges():
    """The paper's [2, 3, 2] m initial error, no disturbance, exact model: no NaN, converges."""
    plant = Plant(MODEL, ground=None, x0=_paper_start())
    log = fly_in_process(plant, GeometricSE3(MODEL), Spiral(), 30.0)
    assert np.all(np.isfinite(log.x))
    err = np.linalg.norm(log.pos_error, axis=1)
    assert err[0] == pytest.approx(math.sqrt(17.0))
    assert np.max(err[log.t >= 20.0]) < 1e-3
    # the tilt stays sane on the way (the feedback bound): below 60 deg
    tilt = [math.degrees(math.acos(min(1.0, mrp.body_to_earth(s)[2, 2]))) for s in log.x[::50, 6:9]]
    assert max(tilt) < 60.0


def test_paper_disturbance_bounded(paper_flight):
    log = paper_flight
    assert np.all(np.isfinite(log.x))
    whole = log.rms()
    after = log.rms(t_from=10.0)
    print("SE3 paper scenario m0=0.9m RMS whole:", whole, " t>=10 s:", after)
    # measured: whole ~ [0.176, 0.267, 0.205], t>=10 s ~ [0.013, 0.019, 0.075] m
    assert np.all(after < [0.03, 0.03, 0.10])
    assert np.max(np.abs(log.pos_error[log.t >= 10.0])) < 0.3
    # no integral action: the vertical error does not vanish with m0 = 0.9 m
    assert after[2] > 0.03


def _constant_force_offset(accel):
    ref_pos = [0.0, 0.0, -5.0]
    F = np.array([2.0, -1.0, 0.0])
    plant = Plant(MODEL, disturbance=ConstantDisturbance(F), ground=None, x0=_start_on(Hover(ref_pos).sample(0.0)))
    log = fly_in_process(plant, GeometricSE3(MODEL, accel=accel), Hover(ref_pos), 15.0)
    return log.pos_error[-1], F / (MODEL.mass * SE3Gains().kx)


def test_constant_disturbance_leaves_lee_offset():
    """Without an observer a constant force gives Lee's static error F / (m k_x)."""
    err, expected = _constant_force_offset("measured")
    assert np.allclose(err, expected, atol=1e-6)


def test_model_acceleration_is_biased_by_unmodelled_force():
    """accel="model": the unmodelled force biases W_d and so the static error (docstring: 2.7x)."""
    err, expected = _constant_force_offset("model")
    ratio = err[0:2] / expected[0:2]
    assert np.all(ratio > 2.0) and np.all(ratio < 3.5)
    with pytest.raises(ValueError):
        GeometricSE3(MODEL, accel="guess")


def test_deterministic():
    def run():
        plant = Plant(MODEL, disturbance=PaperDisturbance(), ground=None, x0=_paper_start())
        return fly_in_process(plant, GeometricSE3(MODEL.scaled(0.9)), Spiral(), 3.0)

    a, b = run(), run()
    assert np.array_equal(a.x, b.x)
    assert np.array_equal(a.torque_d, b.torque_d)


def test_flatness_rates_match_finite_differences():
    """With k_x = k_v = 0, R_d, W_d, dW_d depend on the reference only: compare with FD of R_d."""
    gains = dataclasses.replace(SE3Gains(), kx=0.0, kv=0.0)
    c = GeometricSE3(MODEL, gains)
    traj = _YawingSpiral()
    x = np.zeros(16)

    def at(t):
        c.update(t, x, traj.sample(t))
        d = c.diagnostics()
        return mrp.body_to_earth(d.sigma_d), d.omega_d_body

    h = 1e-4
    for t in (1.0, 7.3, 18.0):
        Rm, wm = at(t - h)
        Rp, wp = at(t + h)
        R0, w0 = at(t)
        S = R0.T @ (Rp - Rm) / (2 * h)
        w_fd = np.array([S[2, 1], S[0, 2], S[1, 0]])
        assert np.allclose(w0, w_fd, atol=1e-6), (w0, w_fd)
        # R_d yaws with the reference heading
        assert math.atan2(R0[1, 0], R0[0, 0]) == pytest.approx(traj.sample(t)[15], abs=0.05)
        # dW_d: the moment with W = W_d and R = R_d is exactly the feedforward J dW_d + W x J W
        xs = np.zeros(16)
        xs[6:9] = mrp.from_dcm(R0)
        xs[9:12] = w0
        _, tau = c.update(t, xs, traj.sample(t))
        dw_fd = (wp - wm) / (2 * h)
        J = np.array(MODEL.inertia_diag)
        expected = J * dw_fd + np.cross(w0, J * w0)
        assert np.allclose(tau, expected, atol=1e-6), (tau, expected)


def test_rejects_bad_gains():
    with pytest.raises(TypeError):
        GeometricSE3(MODEL, gains=object())
    with pytest.raises(ValueError):
        GeometricSE3(MODEL, gains=dataclasses.replace(SE3Gains(), kx=math.nan))
