"""First-order thrust and torque actuators (eq. 16) with saturation, inside the plant."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from controller.model.vehicle import VehicleModel
from sitl.physics.actuators import FirstOrderLag, lag_decay, lag_response, saturate_thrust, saturate_torque
from sitl.physics.plant import Plant

MODEL = VehicleModel(thrust_lag=0.05, torque_lag=0.02, thrust_max=80.0, torque_max=1.5)


def _free(x_thrust=0.0, torque=(0.0, 0.0, 0.0), model=MODEL):
    x0 = np.zeros(16)
    x0[2] = -1000.0
    x0[12] = x_thrust
    x0[13:16] = torque
    return Plant(model, ground=None, x0=x0)


def test_thrust_step_response_is_first_order_with_the_model_lag():
    p = _free()
    Td = 50.0
    for k in range(1, 201):
        p.step(Td, np.zeros(3))
        t = k * p.dt
        assert p.x[12] == pytest.approx(Td * (1.0 - math.exp(-t / MODEL.thrust_lag)), rel=1e-12, abs=1e-12)
    # one time constant: 63.2 %
    p2 = _free()
    p2.step(Td, np.zeros(3), n=50)
    assert p2.x[12] / Td == pytest.approx(1.0 - math.exp(-1.0), rel=1e-12)


def test_sign_of_eq16_error_decays():
    # T above the command must come down towards it (eq. 10's sign would drive it away)
    p = _free(x_thrust=60.0)
    p.step(20.0, np.zeros(3), n=300)
    assert 20.0 < p.x[12] < 20.0 + 40.0 * math.exp(-0.3 / MODEL.thrust_lag) * 1.0001


def test_torque_lag_per_axis_uses_torque_lag():
    p = _free()
    cmd = np.array([0.5, -0.3, 0.1])
    p.step(0.0, cmd, n=20)  # one torque time constant
    np.testing.assert_allclose(p.x[13:16], cmd * (1.0 - math.exp(-1.0)), rtol=1e-12)


def test_matches_ode_solution_with_varying_commands():
    rng = np.random.default_rng(3)
    cmds = rng.uniform(0.0, 70.0, 30)
    p = _free()
    T = 0.0
    for c in cmds:
        p.step(c, np.zeros(3), n=4)
        sol = solve_ivp(lambda t, y: [(c - y[0]) / MODEL.thrust_lag], (0, 4 * p.dt), [T], rtol=1e-12, atol=1e-12)
        T = sol.y[0, -1]
        assert p.x[12] == pytest.approx(T, rel=1e-9)


def test_thrust_saturates_at_model_limits():
    p = _free()
    p.step(1e6, np.zeros(3), n=2000)
    assert p.x[12] == pytest.approx(MODEL.thrust_max, rel=1e-9)
    assert p.x[12] <= MODEL.thrust_max
    p.step(-1e6, np.zeros(3), n=2000)
    assert 0.0 <= p.x[12] < 1e-9


def test_torque_saturates_per_axis():
    p = _free()
    p.step(0.0, np.array([100.0, -100.0, 0.7]), n=1000)
    np.testing.assert_allclose(p.x[13:16], [1.5, -1.5, 0.7], rtol=1e-9)
    assert np.all(np.abs(p.x[13:16]) <= MODEL.torque_max)


def test_saturated_thrust_limits_acceleration():
    # with T clipped to thrust_max, the climb acceleration is (thrust_max - m g) / m at most
    p = _free(x_thrust=MODEL.thrust_max)
    p.step(1e9, np.zeros(3), n=1000)
    a = (MODEL.gravity - MODEL.thrust_max / MODEL.mass)
    assert p.x[5] == pytest.approx(a * 1.0, rel=1e-9)


def test_scalar_helpers_and_first_order_lag_class():
    assert saturate_thrust(-1.0, 10.0) == 0.0
    assert saturate_thrust(11.0, 10.0) == 10.0
    assert saturate_thrust(3.0, 10.0) == 3.0
    assert saturate_torque(-5.0, 2.0) == -2.0
    assert saturate_torque(5.0, 2.0) == 2.0
    assert lag_response(0.0, 1.0, lag_decay(0.05, 0.05)) == pytest.approx(1 - math.exp(-1))
    lag = FirstOrderLag(0.05, 0.0, MODEL.thrust_max)
    p = _free()
    for c in (10.0, 90.0, 30.0, -5.0):
        for _ in range(25):
            lag.step(c, 0.001)
            p.step(c, np.zeros(3))
        assert lag.value == pytest.approx(p.x[12], rel=1e-12, abs=1e-12)
    with pytest.raises(ValueError):
        FirstOrderLag(0.0, 0.0, 1.0)
