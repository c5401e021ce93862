"""The Wang & Su controller (controller/wang_su.py) in closed loop with the real plant.

Section VI scenario: m = 4 kg, J = diag(0.08, 0.08, 0.14), spiral (58),
disturbances (59)-(60), start at [2, 3, 5] m, plant RK4 at 1 ms, control at
2 ms (500 Hz), nominal m0/m = J0/J in {0.9, 1.0, 1.1}. RMS over t >= 10 s
(NOTES.md: Table I cannot include the initial transient).
"""

import dataclasses

import numpy as np
import pytest

from controller.params import param_table
from controller.trajectory import Hover, Spiral
from controller.model.vehicle import VehicleModel
from controller.laws.wang_su import WangSu, WangSuGains
from sitl.physics.disturbances import ConstantDisturbance, PaperDisturbance
from sitl.runtime.inprocess import fly_in_process
from sitl.physics.plant import Plant

TRUE = VehicleModel()  # Section VI: 4 kg, diag(0.08, 0.08, 0.14)
TABLE_I = np.array([0.0660, 0.0640, 0.0396])  # m, proposed controller, x/y/z
RATIOS = (0.9, 1.0, 1.1)


def _x0(pos, vel=(0.0, 0.0, 0.0), sigma=(0.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0)):
    x = np.zeros(16)
    x[0:3] = pos
    x[3:6] = vel
    x[6:9] = sigma
    x[9:12] = omega
    x[12] = TRUE.hover_thrust  # T(0) = m g
    return x


def _flight(variant, ratio, trajectory, x0, duration, disturbance=None, gains=WangSuGains()):
    plant = Plant(TRUE, disturbance=disturbance, ground=None, dt=0.001, x0=x0)
    ctl = WangSu(TRUE.scaled(ratio), gains, dt=0.002, variant=variant)
    return fly_in_process(plant, ctl, trajectory, duration, control_dt=0.002), ctl


def _on_reference(trajectory):
    r = trajectory.sample(0.0)
    return _x0(r[0:3], r[3:6])


# ---------------------------------------------------------------- interface


def test_gains_are_ws_parameters():
    specs = param_table(WangSuGains)
    names = [s.name for s in specs]
    assert all(n.startswith("WS_") and len(n) <= 16 for n in names)
    assert len(set(names)) == len(names)
    assert {"WS_K1", "WS_K2", "WS_K3", "WS_K4", "WS_KA1", "WS_KA2", "WS_KB1", "WS_KB2", "WS_EPS1",
            "WS_W0_XY", "WS_W0_Z", "WS_W1", "WS_T_LAG", "WS_TAU_LAG"} <= set(names)
    g = WangSuGains()
    for s in specs:  # every default inside its bounds, every field has a unit or is dimensionless
        assert s.lo <= getattr(g, s.field) <= s.hi
    # Section VI values
    assert (g.k2, g.k3, g.k4, g.k_a1, g.k_a2, g.k_b1, g.k_b2, g.eps1) == (3.5, 2, 0.2, 1.5, 1.5, 2.5, 2.5, 0.1)


def test_set_param_and_bad_arguments():
    c = WangSu(TRUE)
    assert c.set_param("WS_W1", 35.0) == 35.0
    assert c.gains.w1 == 35.0
    with pytest.raises(ValueError):
        c.set_param("WS_W1", -1.0)
    with pytest.raises(KeyError):
        c.set_param("WS_NOPE", 1.0)
    with pytest.raises(ValueError):
        WangSu(TRUE, variant="literal")
    with pytest.raises(ValueError):
        WangSu(TRUE, dataclasses.replace(WangSuGains(), eps1=0.0))


def test_hover_at_rest_commands_the_weight():
    c = WangSu(TRUE)
    x = _x0([1.0, -2.0, -3.0])
    T, tau = c.update(0.0, x, Hover([1.0, -2.0, -3.0]).sample(0.0))
    assert T == pytest.approx(TRUE.hover_thrust, rel=1e-12)
    np.testing.assert_allclose(tau, 0.0, atol=1e-12)
    d = c.diagnostics()
    np.testing.assert_allclose(d.sigma_d, 0.0, atol=1e-15)
    assert d.dist_accel_ned.shape == d.dist_rot.shape == d.omega_d_body.shape == (3,)


def test_reset_restarts_the_observers():
    c = WangSu(TRUE)
    tr = Spiral()
    x = _x0([2.0, 3.0, 5.0])
    first = c.update(0.0, x, tr.sample(0.0))
    for k in range(1, 50):
        c.update(k * 0.002, x, tr.sample(k * 0.002))
    c.reset(0.0, x)
    again = c.update(0.0, x, tr.sample(0.0))
    assert again[0] == first[0]
    np.testing.assert_array_equal(again[1], first[1])


# ---------------------------------------------------------------- no disturbance, m0 = m


@pytest.mark.parametrize("variant", ["repaired", "paper"])
def test_holds_hover_after_an_offset(variant):
    tr = Hover([1.0, -2.0, -3.0])
    x0 = _x0([1.3, -2.2, -2.9], sigma=(0.02, -0.01, 0.0), omega=(0.1, 0.0, -0.05))
    log, _ = _flight(variant, 1.0, tr, x0, 30.0)
    assert np.max(np.abs(log.pos_error[0])) > 0.25  # a real initial error
    rms = log.rms(t_from=20.0)
    assert np.all(rms < 1e-3), rms
    assert np.all(np.isfinite(log.x))


@pytest.mark.parametrize("variant", ["repaired", "paper"])
def test_holds_hover_on_the_reference_exactly(variant):
    tr = Hover([0.0, 0.0, -10.0])
    log, _ = _flight(variant, 1.0, tr, _on_reference(tr), 5.0)
    assert np.max(np.abs(log.pos_error)) < 1e-9


@pytest.mark.parametrize("variant", ["repaired", "paper"])
def test_tracks_the_spiral_without_disturbance(variant):
    tr = Spiral()
    log, _ = _flight(variant, 1.0, tr, _on_reference(tr), 40.0)
    rms = log.rms(t_from=5.0)
    assert np.all(rms < 1e-3), rms
    # it really moves along the spiral (about 5 m of radius)
    assert np.ptp(log.x[:, 1]) > 9.0 and np.ptp(log.x[:, 2]) > 6.0


def test_estimates_a_constant_disturbance_in_hover():
    """z2 -> d1/m0 (m/s^2, NED); B z4 -> J0^-1 d2 (rad/s^2, body) with m0 = m, J0 = J."""
    force = np.array([1.0, -2.0, 3.0])  # N
    torque = np.array([0.05, -0.03, 0.02])  # N m
    tr = Hover([0.0, 0.0, -5.0])
    log, c = _flight("repaired", 1.0, tr, _on_reference(tr), 10.0, ConstantDisturbance(force, torque))
    d = c.diagnostics()
    np.testing.assert_allclose(d.dist_accel_ned, force / TRUE.mass, atol=1e-3)
    np.testing.assert_allclose(d.dist_rot, torque / np.array(TRUE.inertia_diag), rtol=2e-2, atol=1e-3)
    assert np.all(log.rms(t_from=8.0) < 1e-3)  # and rejects it


def test_deterministic():
    tr = Spiral()
    a, _ = _flight("repaired", 0.9, tr, _x0([2.0, 3.0, 5.0]), 3.0, PaperDisturbance())
    b, _ = _flight("repaired", 0.9, tr, _x0([2.0, 3.0, 5.0]), 3.0, PaperDisturbance())
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.torque_d, b.torque_d)


# ---------------------------------------------------------------- Section VI, Table I


@pytest.fixture(scope="module")
def paper_runs():
    """RMS (t >= 10 s) of both variants, 100 s each, for every mass ratio."""
    out = {}
    for variant in ("repaired", "paper"):
        for ratio in RATIOS:
            log, _ = _flight(variant, ratio, Spiral(), _x0([2.0, 3.0, 5.0]), 100.0, PaperDisturbance())
            assert np.all(np.isfinite(log.x))
            out[variant, ratio] = (log.rms(t_from=10.0), log.rms())
    return out


@pytest.mark.parametrize("ratio", RATIOS)
def test_repaired_beats_table_1(paper_runs, ratio):
    after, whole = paper_runs["repaired", ratio]
    assert np.all(after < TABLE_I), (ratio, after)
    # the transient dominates the whole-run figure (NOTES.md: >= ~0.12/0.20/0.13 m)
    assert np.all(whole > after)


@pytest.mark.parametrize("ratio", RATIOS)
def test_paper_variant_falls_short_of_table_1(paper_runs, ratio):
    """As printed the ESO estimate never reaches the actuators: worse than Table I on every axis."""
    after, _ = paper_runs["paper", ratio]
    assert np.all(after > TABLE_I), (ratio, after)
    repaired, _ = paper_runs["repaired", ratio]
    assert np.all(after > 5.0 * repaired), (ratio, after, repaired)


def test_paper_variant_at_m0_09_matches_notes(paper_runs):
    # NOTES.md: about 0.19/0.54/1.40 m with m0 = 0.9 m
    after, _ = paper_runs["paper", 0.9]
    np.testing.assert_allclose(after, [0.19, 0.54, 1.40], rtol=0.05)
    assert np.all(after / TABLE_I > 2.5)
