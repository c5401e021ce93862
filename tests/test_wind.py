"""sitl.physics.wind: Dryden turbulence statistics, gusts, the drag force; composed with the paper's disturbances."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.physics.disturbances import PaperDisturbance, WindDisturbance
from sitl.physics.wind import (
    KNOT, W_VEL, DragParams, Gust, WindParams, dryden_scales, wind_record,
)


def _acf(a: np.ndarray, lag: int) -> float:
    a = a - a.mean()
    return float(np.mean(a[:-lag] * a[lag:]) / np.mean(a * a))


@pytest.mark.parametrize("level", ["light", "moderate", "severe"])
def test_dryden_intensities_and_correlation_match_mil_f_8785c(level):
    mean = 10.0  # m/s from the north: the turbulence sweeps past at 10 m/s
    h = 20.0
    dt = 0.02
    rec = wind_record(WindParams(mean_ned=(mean, 0.0, 0.0), turbulence=level), 20000.0, dt=dt, height=h, seed=3)
    w20 = {"light": 15, "moderate": 30, "severe": 45}[level] * KNOT
    su, sw, lu, lw = dryden_scales(h, w20)
    turb = rec - [mean, 0.0, 0.0]  # u north, v east, w down
    sd = turb.std(axis=0)
    print(f"\n{level}: sigma u, v, w {sd.round(3).tolist()} m/s, MIL-F-8785C {su:.3f}, {su:.3f}, {sw:.3f} m/s")
    np.testing.assert_allclose(sd, [su, su, sw], rtol=0.10)
    # autocorrelation one scale length downwind: e^-1 (u, first order), e^-1 / 2 (v and w, Dryden)
    assert _acf(turb[:, 0], int(round(lu / mean / dt))) == pytest.approx(math.exp(-1.0), abs=0.06)
    assert _acf(turb[:, 2], int(round(lw / mean / dt))) == pytest.approx(0.5 * math.exp(-1.0), abs=0.06)
    assert _acf(turb[:, 1], int(round(lu / mean / dt))) == pytest.approx(0.5 * math.exp(-1.0), abs=0.08)


def test_scales_depend_on_altitude():
    lo = dryden_scales(5.0, 15.0)
    hi = dryden_scales(200.0, 15.0)
    assert lo[1] == hi[1] == pytest.approx(1.5)  # sigma_w = 0.1 W20 at any low altitude
    assert hi[0] < lo[0] and hi[2] > lo[2] and hi[3] > lo[3]  # smaller horizontal intensity, longer scales
    assert dryden_scales(1.0, 15.0) == dryden_scales(10 * 0.3048, 15.0)  # held at 10 ft


def test_gust_is_one_minus_cosine():
    g = Gust(start=1.0, rise=0.5, hold=1.0, amplitude_ned=(0.0, 4.0, 0.0))
    rec = wind_record(WindParams(gusts=(g,)), 4.0, dt=0.01)
    t = np.arange(len(rec)) * 0.01
    for tt, want in ((0.9, 0.0), (1.25, 2.0), (1.5, 4.0), (2.4, 4.0), (2.75, 2.0), (3.1, 0.0)):
        assert rec[int(round(tt / 0.01)), 1] == pytest.approx(want, abs=1e-9), tt
    assert np.all(rec[:, [0, 2]] == 0.0) and t[-1] > 3.0


def test_drag_force_is_px4s_model_and_composes_with_the_paper():
    drag = DragParams()
    d = WindDisturbance(PaperDisturbance(), drag, mass=4.0, home_alt=488.0)
    x = np.zeros(16)
    x[3:6] = [2.0, 0.0, 0.0]  # flying north at 2 m/s, level
    d.params[W_VEL:W_VEL + 3] = [0.0, 1.0, 0.0]  # wind blowing east
    f, tq = d.evaluate(0.0, x)
    f0, tq0 = PaperDisturbance().evaluate(0.0, x)
    va = np.array([2.0, -1.0, 0.0])
    rho = 1.1686  # ISA at 488 m
    expect = -4.0 * (0.15 * va + 0.5 * rho / 100.0 * np.linalg.norm(va) * va)
    np.testing.assert_allclose(f - f0, expect, rtol=1e-3)
    np.testing.assert_array_equal(tq, tq0)  # no wind torque
    x[3:6] = [0.0, 1.0, 0.0]
    f, _ = d.evaluate(0.0, x)
    np.testing.assert_allclose(f, f0, atol=1e-12)  # no airspeed, no drag


@pytest.mark.parametrize("cls,kw,field", [
    (WindParams, {"turbulence": "gale"}, "turbulence"), (WindParams, {"w20": -1.0}, "w20"),
    (WindParams, {"mean_ned": (math.nan, 0.0, 0.0)}, "mean_ned"), (DragParams, {"ballistic_xy": 0.0}, "ballistic_xy"),
    (DragParams, {"momentum_drag_xy": -0.1}, "momentum_drag_xy"), (Gust, {"start": 0.0, "rise": 0.0, "hold": 1.0,
                                                                       "amplitude_ned": (1.0, 0.0, 0.0)}, "rise"),
])
def test_bad_parameters_are_refused_by_name(cls, kw, field):
    with pytest.raises(ValueError, match=f"{cls.__name__}.{field}"):
        cls(**kw)
