"""sitl.physics.rigid_body: eq. (5) right-hand side against a matrix form, and the shadow map."""

from __future__ import annotations

import numpy as np

from controller.math import mrp
from sitl.physics.disturbances import KIND_CONSTANT
from sitl.physics.rigid_body import derivatives, rk4_step, shadow_inplace


def test_derivatives_match_eq5_in_matrix_form():
    rng = np.random.default_rng(11)
    m, J, g = 4.0, np.array([0.08, 0.1, 0.14]), 9.81
    for _ in range(100):
        y = rng.normal(size=12)
        y[6:9] = rng.uniform(-0.6, 0.6, 3)
        u = rng.normal(size=10)
        u[0] = rng.uniform(0, 80)
        out = np.empty(12)
        derivatives(y, u, m, J[0], J[1], J[2], g, out)
        s, w = y[6:9].copy(), y[9:12]
        R = mrp.body_to_earth(s)
        e3 = np.array([0.0, 0.0, 1.0])
        np.testing.assert_allclose(out[0:3], y[3:6], atol=1e-14)
        np.testing.assert_allclose(out[3:6], g * e3 + (-R @ e3 * u[0] + u[4:7]) / m, atol=1e-12)
        np.testing.assert_allclose(out[6:9], mrp.kinematics_matrix(s) @ w, atol=1e-13)
        np.testing.assert_allclose(out[9:12], (-np.cross(w, J * w) + u[1:4] + u[7:10]) / J, atol=1e-12)


def test_sigma_dot_is_consistent_with_dcm_derivative():
    # dC/dt = -[w x] C for C(sigma) earth-to-body, with sigma_dot from the kernel
    s = np.array([0.2, -0.3, 0.1])
    w = np.array([0.7, -0.4, 1.1])
    y = np.zeros(12)
    y[6:9] = s
    y[9:12] = w
    out = np.empty(12)
    derivatives(y, np.zeros(10), 1.0, 1.0, 1.0, 1.0, 0.0, out)
    h = 1e-6
    dC = (mrp.dcm(s + h * out[6:9]) - mrp.dcm(s - h * out[6:9])) / (2 * h)
    np.testing.assert_allclose(dC, -mrp.skew(w) @ mrp.dcm(s), atol=1e-8)


def test_rk4_step_exact_for_cubic_input_free_motion():
    # no thrust, constant disturbance force: position is quadratic in t, RK4 exact
    y = np.zeros(12)
    u = np.zeros(10)
    u[4:7] = [1.0, 2.0, -3.0]
    dpar = np.zeros(30)
    dpar[0:3] = u[4:7]  # the same force as a KIND_CONSTANT model, evaluated at every stage
    work = np.empty(60)
    for _ in range(10):
        rk4_step(y, 0.1, 0.0, u, u.copy(), u.copy(), KIND_CONSTANT, dpar, 2.0, 1.0, 1.0, 1.0, 9.81, work)
    np.testing.assert_allclose(y[0:3], 0.5 * np.array([0.5, 1.0, -1.5 + 9.81]) * 1.0, atol=1e-12)


def test_shadow_inplace():
    y = np.zeros(12)
    y[6:9] = [0.3, 0.2, 0.1]
    assert not shadow_inplace(y, 6)
    np.testing.assert_array_equal(y[6:9], [0.3, 0.2, 0.1])
    s = np.array([1.2, -0.5, 0.4])
    y[6:9] = s
    assert shadow_inplace(y, 6)
    np.testing.assert_allclose(y[6:9], -s / (s @ s))
    np.testing.assert_allclose(mrp.dcm(y[6:9].copy()), mrp.dcm(s), atol=1e-14)
