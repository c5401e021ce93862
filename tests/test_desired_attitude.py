"""Theorem 1 corrected (controller/desired_attitude.py): sigma_d, omega_d, omega_d_dot from delta."""

import numpy as np
import pytest

from controller.math import mrp
from controller.laws.desired_attitude import (
    GAMMA_MIN_RATIO,
    T_MIN,
    desired_attitude,
    desired_attitude_heading,
    desired_sigma,
    gamma_matrix,
)

E3 = np.array([0.0, 0.0, 1.0])


def _delta(t, tilt=1.0):
    """A smooth thrust vector (N, NED) swinging up to ~50 deg (tilt=1) from vertical."""
    return np.array(
        [
            tilt * (18.0 * np.sin(0.7 * t) + 4.0),
            tilt * (-15.0 * np.cos(1.3 * t)),
            35.0 + 6.0 * np.sin(0.5 * t),
        ]
    )


def _delta_dot(t, tilt=1.0):
    return np.array(
        [tilt * 18.0 * 0.7 * np.cos(0.7 * t), tilt * 15.0 * 1.3 * np.sin(1.3 * t), 3.0 * np.cos(0.5 * t)]
    )


def _delta_ddot(t, tilt=1.0):
    return np.array(
        [
            -tilt * 18.0 * 0.49 * np.sin(0.7 * t),
            tilt * 15.0 * 1.69 * np.cos(1.3 * t),
            -1.5 * np.sin(0.5 * t),
        ]
    )


TIMES = np.linspace(0.0, 9.0, 13)


def test_analytic_delta_derivatives_are_right():
    h = 1e-5
    for t in TIMES:
        np.testing.assert_allclose(_delta_dot(t), (_delta(t + h) - _delta(t - h)) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(_delta_ddot(t), (_delta_dot(t + h) - _delta_dot(t - h)) / (2 * h), atol=1e-7)


@pytest.mark.parametrize("t", TIMES)
def test_thrust_vector_is_reproduced(t):
    d = _delta(t)
    T, s, _, _ = desired_attitude(d, _delta_dot(t), _delta_ddot(t))
    assert T == pytest.approx(np.linalg.norm(d), rel=1e-15)
    assert s[2] == 0.0
    np.testing.assert_allclose(mrp.body_to_earth(s) @ E3 * T, d, atol=1e-12)
    T2, s2 = desired_sigma(d)
    assert T2 == T
    np.testing.assert_allclose(s2, s, rtol=1e-15, atol=1e-17)


def test_sign_convention_small_roll():
    # roll right by phi (body y toward down): body z = R e3 = [0, -sin phi, cos phi]
    phi = 0.01
    T, s = desired_sigma(np.array([0.0, -np.sin(phi), np.cos(phi)]) * 40.0)
    np.testing.assert_allclose(s, [np.tan(phi / 4), 0.0, 0.0], atol=1e-12)


def test_eq17_printed_form_equals_the_identity_form():
    d = _delta(2.0)
    T = np.linalg.norm(d)
    eta = np.sqrt(d[2] / (2 * T) + 0.5)
    expected = np.array([-d[1], d[0], 0.0]) / (2 * T * eta * (1 + eta))
    np.testing.assert_allclose(desired_sigma(d)[1], expected, rtol=1e-14)


@pytest.mark.parametrize("t", TIMES)
def test_omega_d_matches_finite_difference_of_sigma_d(t):
    h = 1e-5
    _, s, w, _ = desired_attitude(_delta(t), _delta_dot(t), _delta_ddot(t))
    sp = desired_sigma(_delta(t + h))[1]
    sm = desired_sigma(_delta(t - h))[1]
    # w from the attitude itself: dC/dt C^T = -[w x], independent of G
    W = -((mrp.dcm(sp) - mrp.dcm(sm)) / (2 * h)) @ mrp.dcm(s).T
    np.testing.assert_allclose(w, [W[2, 1], W[0, 2], W[1, 0]], atol=1e-8)
    np.testing.assert_allclose(mrp.kinematics_matrix(s) @ w, (sp - sm) / (2 * h), atol=1e-9)
    assert np.max(np.abs(w)) > 0.05  # a real rotation, not a trivially zero rate


@pytest.mark.parametrize("t", TIMES)
def test_omega_d_dot_matches_finite_difference_of_omega_d(t):
    h = 1e-4

    def w_at(tt):
        return desired_attitude(_delta(tt), _delta_dot(tt), _delta_ddot(tt))[2]

    wd = desired_attitude(_delta(t), _delta_dot(t), _delta_ddot(t))[3]
    np.testing.assert_allclose(wd, (w_at(t + h) - w_at(t - h)) / (2 * h), atol=1e-7)
    assert np.max(np.abs(wd)) > 0.05


@pytest.mark.parametrize("t", TIMES)
def test_corrected_gamma_equals_chain_rule(t):
    d, dd = _delta(t), _delta_dot(t)
    w = desired_attitude(d, dd, _delta_ddot(t))[2]
    np.testing.assert_allclose(gamma_matrix(d) @ dd, w, atol=1e-12)


def test_pure_thrust_change_does_not_rotate():
    """The printed (19) fails this; the corrected Gamma and the chain rule pass."""
    d = _delta(1.0)
    dd = 0.3 * d  # delta grows along itself: only T_d changes
    _, _, w, wd = desired_attitude(d, dd, np.zeros(3))
    np.testing.assert_allclose(w, 0.0, atol=1e-14)
    np.testing.assert_allclose(gamma_matrix(d) @ dd, 0.0, atol=1e-14)


@pytest.mark.parametrize(
    "delta",
    [
        np.zeros(3),
        np.array([1e-12, -1e-12, 1e-12]),
        np.array([0.0, 0.0, -30.0]),  # thrust vector straight up: inverted
        np.array([1e-9, 0.0, -30.0]),
        np.array([0.5, -0.2, -30.0]),  # within the gamma floor
        np.array([30.0, 0.0, 0.0]),  # horizontal: regular, 90 deg tilt
    ],
)
def test_finite_near_the_singularities(delta):
    dd = np.array([3.0, -2.0, 1.0])
    ddd = np.array([-1.0, 4.0, 2.0])
    T, s, w, wd = desired_attitude(delta, dd, ddd)
    assert T >= T_MIN
    for v in (s, w, wd):
        assert np.all(np.isfinite(v))
    assert np.linalg.norm(s) <= 1.0 + 1e-12
    assert np.all(np.isfinite(gamma_matrix(delta)))


def test_regular_just_outside_the_gamma_floor():
    # gamma/T slightly above the floor: still the exact Theorem 1 (R_d e3 T_d = delta)
    tilt = np.arccos(GAMMA_MIN_RATIO * 2 - 1.0)  # 1 + cos(tilt) = 2 * floor
    d = 20.0 * np.array([np.sin(tilt), 0.0, np.cos(tilt)])
    T, s = desired_sigma(d)
    np.testing.assert_allclose(mrp.body_to_earth(s) @ E3 * T, d, atol=1e-9)


@pytest.mark.parametrize("i", range(6))
def test_matrix_free_products_equal_the_mrp_matrices(i):
    from controller.laws.desired_attitude import dcm_mul, g_dot_mul, g_inv_mul, g_mul

    rng = np.random.default_rng(i)
    s = rng.normal(size=3) * 0.4
    sd = rng.normal(size=3)
    v = rng.normal(size=3)
    np.testing.assert_allclose(g_mul(s, v), mrp.kinematics_matrix(s) @ v, atol=1e-15)
    np.testing.assert_allclose(g_inv_mul(s, v), mrp.kinematics_matrix_inv(s) @ v, atol=1e-14)
    np.testing.assert_allclose(g_dot_mul(s, sd, v), mrp.kinematics_matrix_dot(s, sd) @ v, atol=1e-15)
    np.testing.assert_allclose(dcm_mul(s, v), mrp.dcm(s) @ v, atol=1e-15)


# ---- a reference heading: the tilt-torsion generalisation ------------------------------------
def _psi(t):
    """A heading sweeping through +-180 deg (rad), with its rates."""
    return 2.5 + 1.1 * t + 0.4 * np.sin(0.9 * t), 1.1 + 0.36 * np.cos(0.9 * t), -0.324 * np.sin(0.9 * t)


def _heading(t, tilt=1.0):
    return desired_attitude_heading(_delta(t, tilt), _delta_dot(t, tilt), _delta_ddot(t, tilt), *_psi(t))


@pytest.mark.parametrize("t", TIMES)
def test_heading_keeps_the_thrust_vector_and_heads_where_told(t):
    T, s, _, _ = _heading(t)
    np.testing.assert_allclose(mrp.body_to_earth(s) @ E3 * T, _delta(t), atol=1e-12)
    level = desired_attitude_heading(np.array([0.0, 0.0, 39.24]), np.zeros(3), np.zeros(3), *_psi(t))[1]
    yaw = mrp.to_euler(level)[2]
    assert abs(np.remainder(yaw - _psi(t)[0] + np.pi, 2 * np.pi) - np.pi) < 1e-12  # exact in level flight


@pytest.mark.parametrize("t", TIMES)
def test_heading_rates_match_finite_differences(t):
    h = 1e-5
    _, s, w, wd = _heading(t)
    sp, sm = _heading(t + h)[1], _heading(t - h)[1]
    W = -((mrp.dcm(sp) - mrp.dcm(sm)) / (2 * h)) @ mrp.dcm(s).T  # dC/dt C^T = -[w x]: the wrap cannot fool it
    np.testing.assert_allclose(w, [W[2, 1], W[0, 2], W[1, 0]], atol=1e-7)
    wp, wm = _heading(t + 10 * h)[2], _heading(t - 10 * h)[2]
    np.testing.assert_allclose(wd, (wp - wm) / (20 * h), atol=1e-6)
    assert abs(w[2]) > 0.5 and np.max(np.abs(wd)) > 0.05


def test_heading_zero_is_theorem_1_bit_for_bit():
    for t in TIMES:
        a = desired_attitude(_delta(t), _delta_dot(t), _delta_ddot(t))
        b = desired_attitude_heading(_delta(t), _delta_dot(t), _delta_ddot(t), 0.0, 0.0, 0.0)
        assert a[0] == b[0] and all(np.array_equal(u, v) for u, v in zip(a[1:], b[1:]))


def test_heading_through_180_deg_is_the_same_attitude_on_both_sides():
    d = _delta(1.0, tilt=0.3)
    zero = np.zeros(3)
    a = desired_attitude_heading(d, zero, zero, np.pi - 1e-9, 0.0, 0.0)[1]
    b = desired_attitude_heading(d, zero, zero, -np.pi + 1e-9, 0.0, 0.0)[1]
    c = desired_attitude_heading(d, zero, zero, np.pi + 1e-9 + 4 * np.pi, 0.0, 0.0)[1]  # unwrapped reference yaw
    np.testing.assert_allclose(mrp.dcm(a), mrp.dcm(b), atol=1e-8)
    np.testing.assert_allclose(mrp.dcm(a), mrp.dcm(c), atol=1e-8)
    assert max(np.linalg.norm(a), np.linalg.norm(b), np.linalg.norm(c)) <= 1.0 + 1e-12


@pytest.mark.parametrize("tilt_deg", [5.0, 14.3, 30.0])
def test_euler_yaw_differs_from_the_torsion_by_at_most_the_second_order_bound(tilt_deg):
    th = np.radians(tilt_deg)
    worst = 0.0
    for az in np.linspace(0.0, 2 * np.pi, 73):
        d = 39.24 * np.array([np.sin(th) * np.cos(az), np.sin(th) * np.sin(az), np.cos(th)])
        for psi in np.linspace(-3.0, 3.0, 13):
            s = desired_attitude_heading(d, np.zeros(3), np.zeros(3), psi, 0.0, 0.0)[1]
            err = np.remainder(mrp.to_euler(s)[2] - psi + np.pi, 2 * np.pi) - np.pi
            worst = max(worst, abs(err))
    bound = np.arctan((1 - np.cos(th)) / (2 * np.sqrt(np.cos(th))))  # max_b |atan(cos(th) tan b) - b|
    assert worst <= bound + 1e-9
    assert worst > 0.99 * bound  # the bound is tight: a real second-order effect
