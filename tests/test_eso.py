"""Linear ESO (controller/eso.py): discretisation, convergence on known disturbances."""

import numpy as np
import pytest

from controller.laws.eso import eso_discretize, eso_gains, eso_step

H = 0.002  # s, the control period


def _run(d_integral, w0, t_end, b_amp=2.0):
    """Plant y_dot = b + d(t), b known and held over each period (as a control input is).

    ``d_integral(t0, t1)`` is the exact integral of d over [t0, t1] per axis.
    Returns times and the z2 history (N, 3).
    """
    mats = eso_discretize(w0, H)
    n = int(round(t_end / H))
    y = np.array([0.3, -0.2, 0.1])
    z1 = np.zeros(3)
    z2 = np.zeros(3)
    ts = np.empty(n)
    zs = np.empty((n, 3))
    for k in range(n):
        t = k * H
        b = b_amp * np.array([np.cos(3 * t), np.sin(2 * t), 1.0])
        ts[k] = t
        zs[k] = z2
        eso_step(z1, z2, b, y, mats)
        y = y + H * b + d_integral(t, t + H)
    return ts, zs


def test_gains_place_both_poles_at_minus_w0():
    g1, g2 = eso_gains(7.0)
    assert np.allclose(np.roots([1.0, g1, g2]), [-7.0, -7.0])


@pytest.mark.parametrize("w0", [5.0, 10.0, 40.0, 300.0])
def test_error_poles_are_the_image_of_the_continuous_ones(w0):
    """Estimation error e = [y - z1, d - z2] of the sampled plant: both poles at exp(-w0 h)."""
    mats = eso_discretize(w0, H)
    A = np.empty((2, 2))
    for j, e in enumerate(([1.0, 0.0], [0.0, 1.0])):
        z1 = np.full(3, -e[0])  # y = 0, d = 0, b = 0
        z2 = np.full(3, -e[1])
        eso_step(z1, z2, np.zeros(3), np.zeros(3), mats)
        y_next = 0.0  # y_{k+1} = y_k + h (b + d)
        A[:, j] = [y_next - z1[0], 0.0 - z2[0]]
    p = np.exp(-w0 * H)
    assert np.trace(A) == pytest.approx(2 * p, rel=1e-12)
    assert np.linalg.det(A) == pytest.approx(p * p, rel=1e-9)


def test_small_step_limit_is_the_continuous_eso():
    mats = eso_discretize(10.0, 1e-6)
    g1, g2 = eso_gains(10.0)
    np.testing.assert_allclose(mats[:, 0] / 1e-6, g1, rtol=1e-4)
    np.testing.assert_allclose(mats[:, 1] / 1e-6, g2, rtol=1e-4)


def test_converges_on_a_constant_disturbance():
    d = np.array([1.7, -0.4, 2.5])
    ts, zs = _run(lambda t0, t1: d * (t1 - t0), 10.0, 3.0)
    assert np.max(np.abs(zs[0] - d)) > 0.3  # starts far away
    late = ts >= 2.0
    # unbiased although b varies: the observer is exact for the sampled plant
    np.testing.assert_allclose(zs[late], np.broadcast_to(d, zs[late].shape), atol=1e-6)


def test_tracks_a_sinusoidal_disturbance_as_the_predicted_filter():
    """z2 = g2/(s^2 + g1 s + g2) d (eq. 28): amplitude and phase of the steady state."""
    a, w = 0.5, np.pi
    w0 = 10.0

    def integral(t0, t1):
        return a / w * (np.cos(w * t0) - np.cos(w * t1)) * np.ones(3)

    ts, zs = _run(integral, w0, 6.0)
    g1, g2 = eso_gains(w0)
    Hjw = g2 / ((1j * w) ** 2 + g1 * 1j * w + g2)
    expected = a * abs(Hjw) * np.sin(w * ts + np.angle(Hjw))
    late = ts >= 2.0
    # half a period of phase lag from sampling: a little slack on the amplitude
    assert np.max(np.abs(zs[late, 0] - expected[late])) < 0.01 * a
    # and with a fast observer it nearly equals the disturbance itself (|1 - H| ~ 2 w / w0)
    ts, zs = _run(integral, 80.0, 3.0)
    late = ts >= 1.0
    assert np.max(np.abs(zs[late, 1] - a * np.sin(w * ts[late]))) < 0.1 * a


@pytest.mark.parametrize("w0", [1200.0, 2000.0])
def test_stable_where_forward_euler_is_not(w0):
    assert w0 * H > 2.0  # forward Euler of the continuous ESO: poles 1 - w0 h, unstable past 2
    d = np.array([1.0, 1.0, 1.0])
    ts, zs = _run(lambda t0, t1: d * (t1 - t0), w0, 0.5)
    assert np.all(np.isfinite(zs))
    np.testing.assert_allclose(zs[-1], d, atol=1e-6)
