"""MRP algebra (controller/mrp.py): orthogonality, composition (8), kinematics (3)-(4), shadow set, conversions."""

import numpy as np
import pytest

from controller.math import mrp

RNG = np.random.default_rng(20150101)


def _random_sigmas(n, rmax=1.0):
    out = []
    for _ in range(n):
        v = RNG.normal(size=3)
        v *= RNG.uniform(0.0, rmax) / np.linalg.norm(v)
        out.append(v)
    return out


SIGMAS = _random_sigmas(20) + [np.zeros(3), np.array([0.0, 0.0, 1.0]), np.array([0.6, -0.8, 0.0])]


@pytest.mark.parametrize("s", SIGMAS)
def test_dcm_is_a_rotation(s):
    C = mrp.dcm(s)
    np.testing.assert_allclose(C @ C.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(C) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(mrp.body_to_earth(s), C.T, atol=0)


def test_dcm_small_rotation_about_x_is_earth_to_body():
    # sigma = r tan(phi/4): a small roll phi; earth-to-body C = I - phi [e1 x]
    phi = 1e-4
    C = mrp.dcm(np.array([np.tan(phi / 4), 0.0, 0.0]))
    np.testing.assert_allclose(C, np.eye(3) - phi * mrp.skew(np.array([1.0, 0, 0])), atol=1e-8)


@pytest.mark.parametrize("i", range(10))
def test_composition_equals_matrix_product(i):
    s1, s2 = _random_sigmas(2)
    s12 = mrp.compose(s1, s2)
    np.testing.assert_allclose(mrp.dcm(s12), mrp.dcm(s1) @ mrp.dcm(s2), atol=1e-12)


def test_inverse_composes_to_identity():
    (s,) = _random_sigmas(1)
    np.testing.assert_allclose(mrp.compose(s, mrp.inverse(s)), np.zeros(3), atol=1e-15)


def _omega_path(t):
    return np.array([0.7 * np.sin(1.3 * t), -0.4 + 0.5 * np.cos(0.9 * t), 0.8 * np.sin(0.4 * t + 1.0)])


def _integrate_sigma(s0, t_end, n):
    """RK4 of sigma_dot = G(sigma) omega(t), no shadow switch (|sigma| stays < 1 here)."""
    h = t_end / n
    s = s0.copy()
    t = 0.0
    for _ in range(n):
        k1 = mrp.kinematics_matrix(s) @ _omega_path(t)
        k2 = mrp.kinematics_matrix(s + 0.5 * h * k1) @ _omega_path(t + 0.5 * h)
        k3 = mrp.kinematics_matrix(s + 0.5 * h * k2) @ _omega_path(t + 0.5 * h)
        k4 = mrp.kinematics_matrix(s + h * k3) @ _omega_path(t + h)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += h
    return s


@pytest.mark.parametrize("s", SIGMAS[:8])
def test_kinematics_matches_dcm_derivative(s):
    """sigma_dot = G(sigma) w  <=>  dC/dt C^T = -[w x] (C earth-to-body, w body rates)."""
    w = np.array([0.3, -1.1, 0.7])
    h = 1e-6
    sd = mrp.kinematics_matrix(s) @ w
    Cdot = (mrp.dcm(s + h * sd) - mrp.dcm(s - h * sd)) / (2 * h)
    W = Cdot @ mrp.dcm(s).T
    np.testing.assert_allclose(W, -mrp.skew(w), atol=1e-8)


def test_kinematics_along_an_integrated_path():
    s0 = np.array([0.1, -0.2, 0.05])
    t_end, n = 1.0, 2000
    s1 = _integrate_sigma(s0, t_end, n)
    # integrate dC/dt = -[w x] C independently (RK4 on the matrix) and compare
    h = t_end / n
    C = mrp.dcm(s0)
    t = 0.0
    f = lambda t, C: -mrp.skew(_omega_path(t)) @ C  # noqa: E731
    for _ in range(n):
        k1 = f(t, C)
        k2 = f(t + h / 2, C + h / 2 * k1)
        k3 = f(t + h / 2, C + h / 2 * k2)
        k4 = f(t + h, C + h * k3)
        C = C + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += h
    np.testing.assert_allclose(mrp.dcm(s1), C, atol=1e-10)


@pytest.mark.parametrize("s", SIGMAS)
def test_kinematics_inverse(s):
    G = mrp.kinematics_matrix(s)
    np.testing.assert_allclose(mrp.kinematics_matrix_inv(s) @ G, np.eye(3), atol=1e-13)


@pytest.mark.parametrize("s", SIGMAS[:8])
def test_kinematics_matrix_dot_vs_finite_difference(s):
    sd = np.array([0.4, -0.3, 0.9])
    h = 1e-6
    fd = (mrp.kinematics_matrix(s + h * sd) - mrp.kinematics_matrix(s - h * sd)) / (2 * h)
    np.testing.assert_allclose(mrp.kinematics_matrix_dot(s, sd), fd, atol=1e-9)


def test_shadow_switch_keeps_attitude_and_continues_kinematics():
    # a rotation just past a half turn: |sigma| > 1
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    s = axis * np.tan(1.05 * np.pi / 4)
    assert np.linalg.norm(s) > 1
    sh = mrp.shadow(s)
    assert np.linalg.norm(sh) < 1
    np.testing.assert_allclose(mrp.dcm(sh), mrp.dcm(s), atol=1e-13)
    # inside the ball shadow() is the identity
    np.testing.assert_array_equal(mrp.shadow(sh), sh)
    # the attitude rate is the same from either set: C_dot C^T = -[w x] from both
    w = np.array([0.2, 0.5, -0.3])
    h = 1e-6
    for v in (s, sh):
        sd = mrp.kinematics_matrix(v) @ w
        Cdot = (mrp.dcm(v + h * sd) - mrp.dcm(v - h * sd)) / (2 * h)
        np.testing.assert_allclose(Cdot @ mrp.dcm(v).T, -mrp.skew(w), atol=1e-7)


def test_shadow_switch_along_a_rotation_is_continuous_in_C():
    """Spin through a full half turn, switching to the shadow set on the way: C never jumps."""
    w = np.array([0.0, 0.0, 2.0])
    h = 1e-3
    s = np.array([0.0, 0.0, 0.9])
    prev = mrp.dcm(s)
    switched = False
    for _ in range(400):
        s = s + h * mrp.kinematics_matrix(s) @ w  # Euler is enough for a continuity check
        sh = mrp.shadow(s)
        switched |= not np.array_equal(sh, s)
        s = sh
        C = mrp.dcm(s)
        assert np.max(np.abs(C - prev)) < 5 * h * np.linalg.norm(w)
        prev = C
    assert switched


@pytest.mark.parametrize("s", SIGMAS)
def test_quaternion_round_trip(s):
    q = mrp.to_quaternion(s)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-14)
    back = mrp.from_quaternion(q)
    np.testing.assert_allclose(mrp.dcm(back), mrp.dcm(s), atol=1e-13)
    # and -q is the same rotation
    np.testing.assert_allclose(mrp.dcm(mrp.from_quaternion(-q)), mrp.dcm(s), atol=1e-13)


def test_quaternion_is_body_to_ned_hamilton():
    # yaw of +90 deg: body x (forward) points east; q = [cos45, 0, 0, sin45]
    q = np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])
    R = mrp.body_to_earth(mrp.from_quaternion(q))
    np.testing.assert_allclose(R @ np.array([1.0, 0, 0]), [0.0, 1.0, 0.0], atol=1e-15)


@pytest.mark.parametrize("s", SIGMAS)
def test_from_dcm_round_trip(s):
    back = mrp.from_dcm(mrp.body_to_earth(s))
    np.testing.assert_allclose(mrp.dcm(back), mrp.dcm(s), atol=1e-12)


@pytest.mark.parametrize(
    "rpy", [(0.1, -0.2, 0.3), (-1.0, 0.5, 3.0), (0.0, 0.0, -2.5), (0.7, 1.2, 0.0)]
)
def test_euler_round_trip(rpy):
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    R = Rz @ Ry @ Rx  # ZYX, body-to-NED
    np.testing.assert_allclose(mrp.to_euler(mrp.from_dcm(R)), rpy, atol=1e-12)


def test_error_is_the_relative_attitude_for_every_pair_even_a_full_turn_apart():
    s, sd = np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0, 1.0])  # yaw -180 and +180 deg: one attitude
    assert np.all(np.isnan(mrp.compose(s, -sd))) or not np.all(np.isfinite(mrp.compose(s, -sd)))
    np.testing.assert_allclose(mrp.error(s, sd), 0.0, atol=1e-15)
    rng = np.random.default_rng(3)
    for _ in range(200):
        a = mrp.shadow(rng.normal(size=3))
        b = mrp.shadow(rng.normal(size=3))
        if rng.random() < 0.3:  # near the singular pairs
            b = -a / np.dot(a, a) * (1 + 1e-6 * rng.normal())
        e = mrp.error(a, b)
        assert np.linalg.norm(e) <= 1.0 + 1e-12
        np.testing.assert_allclose(mrp.dcm(e), mrp.dcm(a) @ mrp.dcm(b).T, atol=1e-9)
