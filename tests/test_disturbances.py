"""Disturbance models: values, effect in the plant, and the compound disturbances of eq. (12)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.model.vehicle import VehicleModel
from sitl.physics.disturbances import (
    ConstantDisturbance,
    HarmonicDisturbance,
    NoDisturbance,
    PaperDisturbance,
    compound_rotational,
    compound_translational,
)
from sitl.physics.plant import Plant

MODEL = VehicleModel()


def test_no_disturbance_is_zero():
    f, tq = NoDisturbance().evaluate(1.234)
    assert np.all(f == 0) and np.all(tq == 0)


def test_paper_disturbance_is_eqs_59_60():
    d = PaperDisturbance()
    for t in (0.0, 0.37, 5.0, 12.5, 99.9):
        s, c = math.sin(math.pi * t), math.cos(math.pi * t / 10)
        f, tq = d.evaluate(t)
        np.testing.assert_allclose(f, [0.2 * s + 1.5 * c, 0.1 * s + 1.0 * c, 0.1 * s + 2.5 * c], atol=1e-14)
        np.testing.assert_allclose(tq, [0.1 * s + 0.1 * c] * 3, atol=1e-14)
    f2, _ = PaperDisturbance(scale=2.0).evaluate(0.37)
    np.testing.assert_allclose(f2, 2 * d.evaluate(0.37)[0], atol=1e-14)


def test_evaluate_many_matches_evaluate():
    d = PaperDisturbance()
    t = np.linspace(0, 20, 37)
    many = d.evaluate_many(t)
    for k in range(t.size):
        f, tq = d.evaluate(t[k])
        np.testing.assert_array_equal(many[k], np.concatenate([f, tq]))


def test_constant_force_accelerates_with_true_mass():
    f = np.array([2.0, -1.0, 0.5])
    for mass in (4.0, 2.0):
        model = VehicleModel(mass=mass)
        p = Plant(model, disturbance=ConstantDisturbance(force_ned=f), ground=None)  # hovering at T = m g
        p.step(model.hover_thrust, np.zeros(3), n=1000)
        np.testing.assert_allclose(p.x[0:3], 0.5 * f / mass, atol=1e-12)
        np.testing.assert_allclose(p.x[3:6], f / mass, atol=1e-12)


def test_constant_torque_spins_up_with_true_inertia():
    model = VehicleModel(inertia_diag=(0.08, 0.08, 0.14))
    p = Plant(model, disturbance=ConstantDisturbance(torque_body=(0.0, 0.0, 0.07)), ground=None)
    p.step(model.hover_thrust, np.zeros(3), n=500)
    np.testing.assert_allclose(p.x[9:12], [0.0, 0.0, 0.07 / 0.14 * 0.5], atol=1e-12)


def test_paper_disturbance_in_plant_integrates_to_closed_form():
    # T = 0: v(t) = g e3 t + int d1/m, independent of attitude
    p = Plant(MODEL, disturbance=PaperDisturbance(), ground=None, x0=np.zeros(16))
    p.step(0.0, np.zeros(3), n=3000)
    t = p.t
    w1, w2 = math.pi, math.pi / 10
    a = np.array([0.2, 0.1, 0.1])
    b = np.array([1.5, 1.0, 2.5])
    v = (a / w1 * (1 - math.cos(w1 * t)) + b / w2 * math.sin(w2 * t)) / MODEL.mass
    v[2] += MODEL.gravity * t
    np.testing.assert_allclose(p.x[3:6], v, atol=1e-10)


def test_harmonic_generalises_constant():
    h = HarmonicDisturbance(const=[1, 2, 3, 0.1, 0.2, 0.3])
    c = ConstantDisturbance([1, 2, 3], [0.1, 0.2, 0.3])
    for t in (0.0, 3.3):
        for a, b in zip(h.evaluate(t), c.evaluate(t)):
            np.testing.assert_array_equal(a, b)


def test_non_finite_parameters_rejected():
    with pytest.raises(ValueError):
        ConstantDisturbance([math.nan, 0, 0])
    with pytest.raises(ValueError):
        HarmonicDisturbance(sin_amp=math.inf)


def _fd_run(model, dist, x0, T, tau, n=400):
    p = Plant(model, disturbance=dist, ground=None, x0=x0, dt=0.0005)
    xs, ts = [], []
    for _ in range(n):
        xs.append(p.x)
        ts.append(p.t)
        p.step(T, tau)
    return np.array(ts), np.array(xs)


def test_compound_disturbances_match_finite_differences():
    """d1' = v_dot - (g e3 - R e3 T/m0) and w_dot - J0^-1 tau, checked on a real run."""
    model = VehicleModel(inertia_diag=(0.08, 0.09, 0.14))
    nominal = model.scaled(0.9)
    x0 = np.zeros(16)
    x0[6:9] = [0.1, -0.05, 0.2]
    x0[9:12] = [0.5, -0.4, 0.8]
    x0[12] = 42.0
    x0[13:16] = [0.05, -0.02, 0.01]
    dist = PaperDisturbance()
    t, x = _fd_run(model, dist, x0, 42.0, np.array([0.05, -0.02, 0.01]))
    d = dist.evaluate_many(t)
    h = t[1] - t[0]
    vdot = (x[2:, 3:6] - x[:-2, 3:6]) / (2 * h)
    wdot = (x[2:, 9:12] - x[:-2, 9:12]) / (2 * h)
    xm = x[1:-1]
    from controller.math import mrp

    Re3 = np.array([mrp.body_to_earth(np.ascontiguousarray(s))[:, 2] for s in xm[:, 6:9]])
    d1p_fd = vdot - (np.array([0, 0, model.gravity]) - Re3 * xm[:, 12:13] / nominal.mass)
    d1p = compound_translational(xm, d[1:-1, 0:3], model.mass, nominal.mass)
    np.testing.assert_allclose(d1p, d1p_fd, atol=1e-5)
    assert np.max(np.abs(d1p)) > 0.5  # the check is not vacuous
    J0 = np.array(nominal.inertia_diag)
    d2p_fd = wdot - xm[:, 13:16] / J0
    d2p = compound_rotational(xm, d[1:-1, 3:6], model.inertia_diag, nominal.inertia_diag)
    np.testing.assert_allclose(d2p, d2p_fd, atol=1e-4)
    assert np.max(np.abs(d2p)) > 0.1


def test_phased_harmonic_is_the_harmonic_with_phases():
    from sitl.physics.disturbances import PhasedHarmonicDisturbance, from_spec

    const, a, b = [0.5, 0, 0, 0, 0, 0.1], [0.2, 0.1, 0.1, 0.1, 0.1, 0.1], [1.5, 1.0, 2.5, 0.1, 0.1, 0.1]
    t = np.linspace(0.0, 30.0, 61)
    plain = HarmonicDisturbance(const, a, math.pi, b, math.pi / 10).evaluate_many(t)
    zero = PhasedHarmonicDisturbance(const, a, math.pi, 0.0, b, math.pi / 10, 0.0).evaluate_many(t)
    np.testing.assert_array_equal(zero, plain)
    ph = from_spec({"kind": "harmonic", "const": const, "sin_amp": a, "sin_freq": math.pi, "sin_phase": 0.4,
                    "cos_amp": b, "cos_freq": math.pi / 10, "cos_phase": [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]})
    assert isinstance(ph, PhasedHarmonicDisturbance)
    want = (np.array(const) + np.array(a) * np.sin(math.pi * t[:, None] + 0.4)
            + np.array(b) * np.cos(math.pi / 10 * t[:, None] + np.arange(6.0)))
    np.testing.assert_allclose(ph.evaluate_many(t), want, rtol=0, atol=1e-14)
    assert type(from_spec({"kind": "harmonic", "sin_amp": a})) is HarmonicDisturbance  # no phase: the old kind
    # in the plant: the phased model is integrated like any other (a constant channel = ConstantDisturbance)
    f = [0.0, 0.0, -4.0, 0.0, 0.0, 0.0]
    p1 = Plant(MODEL, ground=None, disturbance=PhasedHarmonicDisturbance(const=f, sin_phase=1.0))
    p2 = Plant(MODEL, ground=None, disturbance=ConstantDisturbance(force_ned=f[:3]))
    for p in (p1, p2):
        p.step(MODEL.hover_thrust, np.zeros(3), n=500)
    np.testing.assert_array_equal(p1.x, p2.x)
