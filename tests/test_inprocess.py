"""sitl.runtime.inprocess.fly_in_process: the control loop, the log, the RMS."""

from __future__ import annotations

import numpy as np
import pytest

from controller.laws.base import Controller, Diagnostics
from controller.trajectory import Hover, Spiral
from controller.model.vehicle import VehicleModel
from sitl.physics.disturbances import PaperDisturbance
from sitl.runtime.inprocess import FlightLog, fly_in_process
from sitl.physics.plant import Plant

MODEL = VehicleModel()


class ConstantThrust(Controller):
    """A real (trivial) controller: constant command, records what it is given."""

    def __init__(self, thrust):
        self.thrust = thrust
        self.calls = []
        self.resets = []

    def reset(self, t, x):
        self.resets.append((t, x.copy()))

    def update(self, t, x, ref):
        self.calls.append((t, x.copy(), ref.copy()))
        return self.thrust, np.array([0.0, 0.0, 0.01 * len(self.calls)])

    def update_attitude(self, t, x, sigma_d, omega_d_body, thrust):
        return thrust, np.zeros(3)

    def diagnostics(self):
        k = float(len(self.calls))
        return Diagnostics(np.full(3, k), np.full(3, -k), np.full(3, 0.1), np.full(3, 0.2))

    @property
    def gains(self):
        return None

    def set_gains(self, gains):
        pass


def test_loop_order_and_log_contents():
    x0 = np.zeros(16)
    x0[0:3] = [1.0, -2.0, -3.0]
    x0[12] = MODEL.hover_thrust
    plant = Plant(MODEL, ground=None, x0=x0, t0=2.0)
    ctrl = ConstantThrust(MODEL.hover_thrust)
    traj = Hover([0.0, 0.0, -3.0])
    log = fly_in_process(plant, ctrl, traj, duration=1.0, control_dt=0.004)
    N = 250
    assert isinstance(log, FlightLog)
    assert log.x.shape == (N, 16) and log.ref.shape == (N, 18) and log.t.shape == (N,)
    for a in (log.torque_d, log.dist_accel_ned, log.dist_rot, log.sigma_d, log.omega_d):
        assert a.shape == (N, 3)
    assert plant.steps == 4 * N  # n = control_dt / dt substeps per period
    assert len(ctrl.resets) == 1 and ctrl.resets[0][0] == 2.0
    np.testing.assert_array_equal(ctrl.resets[0][1], x0)
    np.testing.assert_allclose(log.t, 2.0 + 0.004 * np.arange(N), atol=1e-12)
    for k in (0, 1, 100, N - 1):
        tk, xk, rk = ctrl.calls[k]
        assert tk == log.t[k]
        np.testing.assert_array_equal(xk, log.x[k])
        np.testing.assert_array_equal(rk, log.ref[k])
        assert log.torque_d[k, 2] == pytest.approx(0.01 * (k + 1))
        assert log.dist_accel_ned[k, 0] == k + 1  # diagnostics read after the update of period k
    assert log.thrust_d[0] == MODEL.hover_thrust
    # the plant held x0 (hover thrust, no disturbance): constant error [1, -2, 0]
    np.testing.assert_allclose(log.rms(), [1.0, 2.0, 0.0], atol=1e-9)
    assert log.wall_time > 0


def test_rms_window():
    plant = Plant(MODEL, ground=None)
    log = fly_in_process(plant, ConstantThrust(MODEL.hover_thrust), Hover([0, 0, 0]), 1.0)
    log.x[:, 0] = np.where(log.t >= 0.5, 3.0, 0.0)
    assert log.rms(0.5)[0] == pytest.approx(3.0)
    assert log.rms()[0] == pytest.approx(3.0 / np.sqrt(2.0))
    with pytest.raises(ValueError):
        log.rms(5.0)


def test_control_dt_must_be_multiple_of_plant_dt():
    with pytest.raises(ValueError):
        fly_in_process(Plant(MODEL, ground=None), ConstantThrust(0.0), Hover([0, 0, 0]), 0.1, control_dt=0.0025)


def test_deterministic_with_real_controller():
    from controller.laws.wang_su import WangSu

    def run():
        x0 = np.zeros(16)
        x0[0:3] = [2.0, 3.0, 5.0]
        x0[12] = MODEL.hover_thrust
        plant = Plant(MODEL, disturbance=PaperDisturbance(), ground=None, x0=x0)
        return fly_in_process(plant, WangSu(MODEL.scaled(0.9)), Spiral(), 3.0)

    a, b = run(), run()
    for f in ("x", "ref", "thrust_d", "torque_d", "dist_accel_ned", "dist_rot", "sigma_d"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    assert np.all(np.isfinite(a.x))
