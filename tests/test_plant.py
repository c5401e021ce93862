"""The plant: eq. (5) in MRPs, RK4, shadow set, the kernel interface."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.math import mrp
from controller.model.vehicle import VehicleModel
from sitl.physics.disturbances import ConstantDisturbance, PaperDisturbance
from sitl.physics.plant import Plant
from controller.math.mrp import thrust_axis_ned

MODEL = VehicleModel()
ZERO = np.zeros(3)


def _state(pos=(0, 0, 0), vel=(0, 0, 0), sigma=(0, 0, 0), omega=(0, 0, 0), thrust=0.0, torque=(0, 0, 0)):
    x = np.zeros(16)
    x[0:3] = pos
    x[3:6] = vel
    x[6:9] = sigma
    x[9:12] = omega
    x[12] = thrust
    x[13:16] = torque
    return x


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_thrust_axis_is_third_column_of_R():
    rng = np.random.default_rng(1)
    for _ in range(50):
        s = rng.uniform(-1, 1, 3)
        R = mrp.body_to_earth(s)
        np.testing.assert_allclose(thrust_axis_ned(*s), R[:, 2], atol=1e-14)


def test_free_fall_is_exact_parabola():
    x0 = _state(pos=(1.0, -2.0, -100.0), vel=(0.5, 0.0, -3.0), sigma=(0.1, -0.2, 0.3))
    p = Plant(MODEL, ground=None, x0=x0)
    for _ in range(1000):
        p.step(0.0, ZERO)
    t = p.t
    assert t == pytest.approx(1.0, abs=1e-12)
    g = MODEL.gravity
    np.testing.assert_allclose(p.x[0:3], [1.0 + 0.5 * t, -2.0, -100.0 - 3.0 * t + 0.5 * g * t * t], atol=1e-9)
    np.testing.assert_allclose(p.x[3:6], [0.5, 0.0, -3.0 + g * t], atol=1e-9)


def test_constant_thrust_acceleration_uses_true_mass():
    heavy = VehicleModel(mass=8.0)
    x0 = _state(thrust=50.0)
    p = Plant(heavy, ground=None, x0=x0)
    p.step(50.0, ZERO, n=500)
    az = heavy.gravity - 50.0 / 8.0
    assert p.x[5] == pytest.approx(az * 0.5, abs=1e-10)


def test_hover_equilibrium_with_weight_thrust():
    p = Plant(MODEL, ground=None)  # x0=None and no ground: hovering at the origin, T = m g
    assert p.x[12] == MODEL.hover_thrust
    for _ in range(5000):
        p.step(MODEL.hover_thrust, ZERO, n=2)
    assert p.t == pytest.approx(10.0)
    assert np.max(np.abs(p.x[0:12])) < 1e-12
    # and it is not an artefact: 1 % more thrust climbs (z decreases in NED)
    p.step(1.01 * MODEL.hover_thrust, ZERO, n=1000)
    assert p.x[2] < -1e-3


def test_torque_free_rotation_conserves_momentum_and_energy():
    model = VehicleModel(inertia_diag=(0.08, 0.11, 0.14))
    J = np.array(model.inertia_diag)
    x0 = _state(omega=(1.0, 0.4, 2.5), sigma=(0.2, -0.1, 0.05))
    p = Plant(model, ground=None, x0=x0)

    def invariants(x):
        w = x[9:12]
        h_ned = mrp.body_to_earth(np.ascontiguousarray(x[6:9])) @ (J * w)
        return h_ned, 0.5 * w @ (J * w)

    h0, e0 = invariants(p.x)
    worst_h = worst_e = 0.0
    for _ in range(2000):
        p.step(0.0, ZERO, n=10)  # 20 s
        h, e = invariants(p.x)
        worst_h = max(worst_h, np.max(np.abs(h - h0)))
        worst_e = max(worst_e, abs(e - e0))
    assert p.shadow_switches > 0  # the run crosses |sigma| = 1 several times
    assert worst_h < 1e-9 * np.linalg.norm(h0)
    assert worst_e < 1e-9 * e0
    # the rate did change (not a trivial spin about a principal axis)
    assert np.linalg.norm(p.x[9:12] - x0[9:12]) > 0.1


def _rk4_run(dt, t_end=1.0):
    x0 = _state(vel=(1.0, -0.5, 0.2), sigma=(0.05, 0.1, -0.2), omega=(0.3, -0.2, 0.5), thrust=30.0, torque=(0.05, 0.0, -0.05))
    p = Plant(VehicleModel(inertia_diag=(0.08, 0.1, 0.14)), disturbance=PaperDisturbance(), ground=None, dt=dt, x0=x0)
    n = round(t_end / dt)
    p.step(45.0, np.array([0.1, -0.08, 0.05]), n=n)
    assert p.shadow_switches == 0
    return p.x


def test_rk4_is_fourth_order():
    ref = _rk4_run(1.0 / 1024)
    errs = [np.max(np.abs(_rk4_run(h) - ref)) for h in (1.0 / 32, 1.0 / 64, 1.0 / 128)]
    ratios = [errs[i] / errs[i + 1] for i in range(2)]
    for r in ratios:
        assert 13.0 < r < 19.0, (errs, ratios)  # 2^4 = 16


def test_shadow_switch_keeps_sigma_in_unit_ball_and_attitude_continuous():
    rate = 3.0  # rad/s about body z; a principal axis, so the spin stays constant
    p = Plant(MODEL, ground=None, x0=_state(omega=(0.0, 0.0, rate)))
    R_prev = mrp.body_to_earth(np.ascontiguousarray(p.x[6:9]))
    max_norm = 0.0
    max_jump = 0.0
    for k in range(1, 5001):  # 5 s = 15 rad, more than two turns
        p.step(0.0, ZERO)
        s = np.ascontiguousarray(p.x[6:9])
        max_norm = max(max_norm, np.linalg.norm(s))
        R = mrp.body_to_earth(s)
        max_jump = max(max_jump, np.max(np.abs(R - R_prev)))
        R_prev = R
        if k % 250 == 0:
            np.testing.assert_allclose(R, _rz(rate * p.t), atol=1e-10)
    assert p.shadow_switches >= 2
    assert max_norm <= 1.0
    assert max_jump < 1.01 * rate * p.dt  # |dR| <= |w| dt: no jump at a switch


def test_tumbling_stays_in_unit_ball():
    model = VehicleModel(inertia_diag=(0.08, 0.11, 0.14))
    p = Plant(model, ground=None, x0=_state(omega=(4.0, -3.0, 5.0)))
    for _ in range(3000):
        p.step(0.0, np.array([0.5, -0.3, 0.2]), n=1)
        assert np.dot(p.x[6:9], p.x[6:9]) <= 1.0
    assert p.shadow_switches > 3


def test_n_substeps_equal_repeated_single_steps_bit_for_bit():
    dist = PaperDisturbance()
    a = Plant(MODEL, disturbance=dist, ground=None, x0=_state(pos=(2, 3, 5), thrust=39.24))
    b = Plant(MODEL, disturbance=dist, ground=None, x0=_state(pos=(2, 3, 5), thrust=39.24))
    rng = np.random.default_rng(7)
    for _ in range(200):
        T = float(rng.uniform(20, 60))
        tq = rng.uniform(-0.2, 0.2, 3)
        a.step(T, tq, n=2)
        b.step(T, tq)
        b.step(T, tq)
    assert np.array_equal(a.x, b.x)
    assert a.t == b.t


def test_time_is_t0_plus_k_dt():
    p = Plant(MODEL, ground=None, t0=5.0)
    for _ in range(10000):
        p.step(MODEL.hover_thrust, ZERO)
    assert p.steps == 10000
    assert p.t == 5.0 + 10000 * 0.001


def test_non_finite_command_is_rejected_and_state_kept():
    p = Plant(MODEL, ground=None, x0=_state(pos=(0, 0, -10), thrust=39.24))
    p.step(39.24, ZERO, n=3)
    before, t_before = p.x, p.t
    for T, tq in ((math.nan, ZERO), (40.0, np.array([0.0, math.inf, 0.0])), (-math.inf, ZERO)):
        with pytest.raises(ValueError):
            p.step(T, tq)
    assert np.array_equal(p.x, before)
    assert p.t == t_before


def test_x_is_a_copy_and_reset_restarts():
    p = Plant(MODEL, disturbance=ConstantDisturbance((1.0, 0, 0)), ground=None)
    x = p.x
    x[:] = 123.0
    assert p.x[0] == 0.0
    p.step(MODEL.hover_thrust, ZERO, n=100)
    assert p.x[0] > 0.0
    p.reset()
    assert p.t == 0.0 and p.steps == 0 and p.x[0] == 0.0
    with pytest.raises(ValueError):
        p.reset(np.full(16, np.nan))


def test_initial_sigma_outside_unit_ball_is_shadowed():
    s = np.array([0.9, 0.8, 0.3])
    p = Plant(MODEL, ground=None, x0=_state(sigma=s))
    s2 = p.x[6:9]
    assert np.linalg.norm(s2) <= 1.0
    np.testing.assert_allclose(mrp.body_to_earth(np.ascontiguousarray(s2)), mrp.body_to_earth(s), atol=1e-14)


def test_integer_and_list_commands_are_accepted():
    a = Plant(MODEL, ground=None)
    b = Plant(MODEL, ground=None)
    a.step(40, [0, 0, 1], n=2)
    b.step(40.0, np.array([0.0, 0.0, 1.0]), n=2)
    assert np.array_equal(a.x, b.x)


def test_from_scenario_is_the_paper_plant():
    from controller.scenario import load_scenario

    p = Plant.from_scenario(load_scenario("paper"))
    np.testing.assert_array_equal(p.x[0:3], [2.0, 3.0, 5.0])
    assert p.ground is None and p.dt == 0.001 and p.model.mass == 4.0
    np.testing.assert_allclose(p.disturbance.evaluate(0.0)[0], [1.5, 1.0, 2.5])


def test_t_after_is_the_time_the_plant_will_read():
    p = Plant(MODEL, ground=None, x0=_state(pos=(0, 0, -5)))
    for n in (1, 2, 2, 3, 2) * 200:
        ahead = p.t_after(n)
        p.step(MODEL.mass * 9.81, ZERO, n)
        assert p.t == ahead  # bit-equal: announced to the controller as StateMsg.t_next


def test_actuator_gains_scale_the_delivered_command():
    x0 = _state(thrust=MODEL.hover_thrust)
    same = Plant(MODEL, ground=None, x0=x0, thrust_gain=1.0, torque_gain=1.0)
    ref = Plant(MODEL, ground=None, x0=x0)
    for p in (same, ref):
        p.step(45.0, np.array([0.01, -0.02, 0.03]), n=300)
    assert np.array_equal(same.x, ref.x)  # gain 1: bit for bit the plant without gains
    p = Plant(MODEL, ground=None, x0=x0, thrust_gain=0.8, torque_gain=1.5)
    p.step(40.0, np.array([0.0, 0.0, 0.02]), n=2000)  # 2 s = 40 lags: settled
    assert p.x[12] == pytest.approx(32.0, rel=1e-9) and p.x[15] == pytest.approx(0.03, rel=1e-9)
    sat = Plant(MODEL, ground=None, x0=x0, thrust_gain=2.0)
    sat.step(80.0, ZERO, n=2000)
    assert sat.x[12] == pytest.approx(MODEL.thrust_max)  # the gain acts before the saturation
    with pytest.raises(ValueError, match="gains"):
        Plant(MODEL, thrust_gain=0.0)
