"""Wind: a constant mean, Dryden turbulence (MIL-F-8785C), discrete gusts, and the drag that turns it into force.

**Wind at the vehicle** (NED, m/s), updated at every plant step::

    w(t) = w_mean + T_wind [u_g, v_g, w_g](t) + sum of gusts(t)

``T_wind`` turns the turbulence axes (u along the mean wind's horizontal
direction, north when there is none; v to its right; w down) into NED.

**Dryden turbulence**, low-altitude model of MIL-F-8785C (the form of
MATLAB's *Dryden Wind Turbulence Model*; MIL-HDBK-1797 gives the same spectra
at low altitude with its halved scale lengths and doubled ``L`` in the
filters). With ``h`` the altitude above home in feet, held in [10, 1000] ft
(the medium/high-altitude model above 2000 ft is not implemented)::

    sigma_w = 0.1 W20,   sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4
    L_w = h,             L_u = L_v = h / (0.177 + 0.000823 h)^1.2
    H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + (L_u/V) s)
    H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) (L_v/V) s) / (1 + (L_v/V) s)^2     (and H_w alike)

``W20`` is the wind speed 20 ft above ground that sets the intensity: light
15 kt, moderate 30 kt, severe 45 kt. ``V`` is the speed at which the frozen
turbulence sweeps past the vehicle, ``|v - w_mean|``, held at least at
``sigma_u`` (a hovering vehicle in still mean air: the eddies move about at
the turbulence's own rms speed; a choice of this simulator, MATLAB's block
needs ``V > 0``). Each filter is discretised exactly at the plant step (the
first-order one as a Gauss-Markov process, the second-order one as a
cascade of two equal lags whose discrete covariance is
``P - Phi P Phi^T``), with unit-variance states scaled by ``sigma``, so a
change of altitude or speed changes the spectrum without a jump.

**Gusts on demand**: ``Gust(start, rise, hold, amplitude)``, the
"1 - cosine" discrete gust of MIL-F-8785C: ``A/2 (1 - cos(pi (t - start)/rise))``
up over ``rise`` s, ``A`` for ``hold`` s, and down again over ``rise`` s.

**Drag** (:class:`DragParams`; the force enters eq. (5) as part of ``d1`` and
is evaluated at every RK4 stage from the stage's state): with the airspeed
``v_a = C(sigma) (v - w)`` in body axes,

    a_drag = -[mu_xy v_ax, mu_xy v_ay, mu_z v_az] - |v_a| rho / 2 [v_ax / B_xy, v_ay / B_xy, v_az / B_z]
    F_drag = m R a_drag                                                         (N, NED)

the rotor-momentum drag ``mu`` and the ballistic coefficients ``B`` of PX4's
multirotor drag model (EKF2_MCOEF = 0.15 1/s, EKF2_BCOEF_X/Y = 100 kg/m^2;
the vertical ones are this simulator's choice). No wind torque.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from controller.model import atmosphere
from controller.params import check_fields

__all__ = [
    "Gust", "WindParams", "DragParams", "TURBULENCE_W20", "WIND_LEVELS", "KNOT", "FOOT", "dryden_scales",
    "W_VEL", "W_MASS", "W_NP", "drag_into", "pack_drag", "pack_wind", "wind_step", "WIND_NP", "WIND_NS",
    "MAX_GUSTS", "wind_record",
]

KNOT = 0.514444  # m/s
FOOT = 0.3048  # m
TURBULENCE_W20 = {"none": 0.0, "light": 15.0 * KNOT, "moderate": 30.0 * KNOT, "severe": 45.0 * KNOT}  # m/s
#: The turbulence levels by name (``--wind``), calmest first: the keys of :data:`TURBULENCE_W20`.
WIND_LEVELS = tuple(TURBULENCE_W20)
MAX_GUSTS = 8


@dataclass(frozen=True)
class Gust:
    """A discrete "1 - cosine" gust (MIL-F-8785C)."""

    start: float  # s, simulated time the gust begins
    rise: float  # s, from 0 to the full amplitude (and back at the end)
    hold: float  # s, at the full amplitude
    amplitude_ned: tuple[float, float, float]  # m/s, the gust's wind velocity at full strength, NED

    def __post_init__(self) -> None:
        check_fields(self, signed=("start", "amplitude_ned"), positive=("rise",))


@dataclass(frozen=True)
class WindParams:
    mean_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s, the constant wind, NED (blowing towards)
    turbulence: str = "none"  # Dryden intensity: none, light, moderate, severe (W20 15 / 30 / 45 kt)
    w20: float = 0.0  # m/s, the wind 20 ft above ground that sets the intensity; 0: from `turbulence`
    gusts: tuple[Gust, ...] = ()  # discrete gusts on demand

    def __post_init__(self) -> None:
        check_fields(self, signed=("mean_ned",))
        if self.turbulence not in TURBULENCE_W20:
            raise ValueError(f"WindParams.turbulence: {self.turbulence!r} is not one of {', '.join(TURBULENCE_W20)}")
        if len(self.gusts) > MAX_GUSTS:
            raise ValueError(f"WindParams.gusts: at most {MAX_GUSTS}")

    @property
    def intensity_w20(self) -> float:
        """m/s: ``w20`` if set, else the ``turbulence`` preset's."""
        return self.w20 if self.w20 > 0 else TURBULENCE_W20[self.turbulence]

    @property
    def active(self) -> bool:
        return self.intensity_w20 > 0 or any(self.mean_ned) or bool(self.gusts)


@dataclass(frozen=True)
class DragParams:
    momentum_drag_xy: float = 0.15  # 1/s, rotor momentum drag along body x, y; PX4 EKF2_MCOEF
    momentum_drag_z: float = 0.0  # 1/s, along body z (ours: none)
    ballistic_xy: float = 100.0  # kg/m^2, m / (Cd A) along body x, y; PX4 EKF2_BCOEF_X, EKF2_BCOEF_Y
    ballistic_z: float = 50.0  # kg/m^2, along body z (ours: a quadrotor shows more area from above)
    air_density: float = 0.0  # kg/m^3; 0: the standard atmosphere's at the home altitude

    def __post_init__(self) -> None:
        check_fields(self, positive=("ballistic_xy", "ballistic_z"))


def dryden_scales(h_m: float, w20: float) -> tuple[float, float, float, float]:
    """``(sigma_u, sigma_w, L_u, L_w)`` (m/s, m) of the low-altitude model at ``h_m`` m above ground."""
    h = min(max(h_m / FOOT, 10.0), 1000.0)
    c = 0.177 + 0.000823 * h
    sw = 0.1 * w20
    return sw / c ** 0.4, sw, h / c ** 1.2 * FOOT, h * FOOT


# ---- the drag model's slots in a disturbance's parameter array (sitl.physics.disturbances) ---------
W_VEL = 30  # wind velocity NED (3), updated every plant step
W_MASS, W_MU_XY, W_MU_Z, W_K_XY, W_K_Z = 33, 34, 35, 36, 37
W_NP = 38


def pack_drag(drag: DragParams, mass: float, home_alt: float, out: np.ndarray) -> None:
    """Write the drag model of a vehicle of ``mass`` kg into disturbance parameters ``out``."""
    rho = drag.air_density if drag.air_density > 0 else float(atmosphere.density(home_alt))
    out[W_MASS] = mass
    out[W_MU_XY] = drag.momentum_drag_xy
    out[W_MU_Z] = drag.momentum_drag_z
    out[W_K_XY] = 0.5 * rho / drag.ballistic_xy
    out[W_K_Z] = 0.5 * rho / drag.ballistic_z


@njit(cache=True)
def _rotate(s0, s1, s2, v0, v1, v2, sign):
    """``R v`` (sign +1) or ``C v = R^T v`` (sign -1) for ``R = C(sigma)^T``."""
    ss = s0 * s0 + s1 * s1 + s2 * s2
    den = (1.0 + ss) * (1.0 + ss)
    a = sign * 4.0 * (1.0 - ss) / den
    b = 8.0 / den
    c0 = s1 * v2 - s2 * v1
    c1 = s2 * v0 - s0 * v2
    c2 = s0 * v1 - s1 * v0
    d0 = s1 * c2 - s2 * c1
    d1 = s2 * c0 - s0 * c2
    d2 = s0 * c1 - s1 * c0
    return v0 + a * c0 + b * d0, v1 + a * c1 + b * d1, v2 + a * c2 + b * d2


@njit(cache=True)
def drag_into(p, y, out, o):
    """Add the drag force (N, NED) at rigid-body state ``y`` and the wind in ``p`` to ``out[o:o+3]``."""
    s0, s1, s2 = y[6], y[7], y[8]
    a0, a1, a2 = _rotate(s0, s1, s2, y[3] - p[W_VEL], y[4] - p[W_VEL + 1], y[5] - p[W_VEL + 2], -1.0)
    speed = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    kxy = p[W_MU_XY] + p[W_K_XY] * speed
    m = p[W_MASS]
    f0, f1, f2 = _rotate(s0, s1, s2, -m * kxy * a0, -m * kxy * a1, -m * (p[W_MU_Z] + p[W_K_Z] * speed) * a2, 1.0)
    out[o] += f0
    out[o + 1] += f1
    out[o + 2] += f2


# ---- the wind process (Dryden filters, mean, gusts) -------------------------------------------
_MEAN, _W20, _HOME, _DIR, _NG, _GUST = 0, 3, 4, 5, 7, 8  # _DIR: cos, sin of the u axis; _GUST: 6 per gust
WIND_NP = _GUST + 6 * MAX_GUSTS
WIND_NS = 5  # unit-variance filter states: u; v (2); w (2)
WIND_NOISE_PER_STEP = 5


def pack_wind(params: WindParams, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Kernel arrays ``(prm, state)``; the filters start from their stationary distribution."""
    prm = np.zeros(WIND_NP)
    prm[_MEAN:_MEAN + 3] = params.mean_ned
    prm[_W20] = params.intensity_w20
    n, e = params.mean_ned[0], params.mean_ned[1]
    h = math.hypot(n, e)
    prm[_DIR], prm[_DIR + 1] = (n / h, e / h) if h > 0.1 else (1.0, 0.0)
    prm[_NG] = len(params.gusts)
    for i, g in enumerate(params.gusts):
        o = _GUST + 6 * i
        prm[o:o + 6] = (g.start, g.rise, g.hold, *g.amplitude_ned)
    z = rng.standard_normal(5)
    # stationary covariance of the unit second-order filter: [[1/2, 1/4], [1/4, 1/4]]
    st = np.array([z[0], math.sqrt(0.5) * z[1], 0.0, math.sqrt(0.5) * z[3], 0.0])
    for j in (1, 3):
        st[j + 1] = 0.5 * st[j] + math.sqrt(0.25 - 0.125) * z[j + 1]
    return prm, st


@njit(cache=True)
def _first_order(z, a, n):
    return a * z + math.sqrt(1.0 - a * a) * n


@njit(cache=True)
def _second_order(st, j, a, r, n1, n2):
    """One exact step of the unit cascade ``1/(1 + tau s)^2``; returns the Dryden output (unit variance)."""
    z1 = st[j]
    z2 = st[j + 1]
    # Phi = [[a, 0], [r a, a]]; Q = P - Phi P Phi^T with P = [[1/2, 1/4], [1/4, 1/4]]
    q11 = 0.5 * (1.0 - a * a)
    q12 = 0.25 - a * a * (0.5 * r + 0.25)
    q22 = 0.25 - a * a * (0.5 * r * r + 0.5 * r + 0.25)
    l11 = math.sqrt(max(q11, 0.0))
    l21 = q12 / l11 if l11 > 0.0 else 0.0
    l22 = math.sqrt(max(q22 - l21 * l21, 0.0))
    st[j] = a * z1 + l11 * n1
    st[j + 1] = r * a * z1 + a * z2 + l21 * n1 + l22 * n2
    return math.sqrt(3.0) * st[j] + (1.0 - math.sqrt(3.0)) * st[j + 1]


@njit(cache=True)
def _gusts(prm, t, i):
    g = 0.0
    for j in range(int(prm[_NG])):
        o = _GUST + 6 * j
        s = t - prm[o]
        rise = prm[o + 1]
        hold = prm[o + 2]
        if s <= 0.0 or s >= 2.0 * rise + hold:
            continue
        if s < rise:
            f = 0.5 * (1.0 - math.cos(math.pi * s / rise))
        elif s < rise + hold:
            f = 1.0
        else:
            f = 0.5 * (1.0 + math.cos(math.pi * (s - rise - hold) / rise))
        g += f * prm[o + 3 + i]
    return g


@njit(cache=True)
def wind_step(prm, st, noise, k, t, dt, x, dpar, home_down):
    """Advance the turbulence by ``dt`` and write the wind at time ``t`` into ``dpar[W_VEL:W_VEL+3]``.

    ``x`` the plant state (its velocity and down coordinate), ``home_down`` the
    NED down coordinate of the ground at home (altitude 0). Reads 5 normals; returns the cursor.
    """
    m0, m1, m2 = prm[_MEAN], prm[_MEAN + 1], prm[_MEAN + 2]
    w20 = prm[_W20]
    tu = 0.0
    tv = 0.0
    tw = 0.0
    if w20 > 0.0:
        h = min(max((home_down - x[2]) / FOOT, 10.0), 1000.0)
        c = 0.177 + 0.000823 * h
        sw = 0.1 * w20
        su = sw / c ** 0.4
        lu = h / c ** 1.2 * FOOT
        lw = h * FOOT
        r0, r1, r2 = x[3] - m0, x[4] - m1, x[5] - m2
        v = max(math.sqrt(r0 * r0 + r1 * r1 + r2 * r2), su)
        au = math.exp(-dt * v / lu)
        aw = math.exp(-dt * v / lw)
        st[0] = _first_order(st[0], au, noise[k])
        tu = su * st[0]
        tv = su * _second_order(st, 1, au, dt * v / lu, noise[k + 1], noise[k + 2])
        tw = sw * _second_order(st, 3, aw, dt * v / lw, noise[k + 3], noise[k + 4])
    k += WIND_NOISE_PER_STEP
    c, s = prm[_DIR], prm[_DIR + 1]
    dpar[W_VEL] = m0 + c * tu - s * tv + _gusts(prm, t, 0)
    dpar[W_VEL + 1] = m1 + s * tu + c * tv + _gusts(prm, t, 1)
    dpar[W_VEL + 2] = m2 + tw + _gusts(prm, t, 2)
    return k


@njit(cache=True)
def _record(prm, st, noise, dt, x, dpar, out):
    k = 0
    for j in range(out.shape[0]):
        k = wind_step(prm, st, noise[j], 0, j * dt, dt, x, dpar, 0.0)
        for i in range(3):
            out[j, i] = dpar[W_VEL + i]
    return k


def wind_record(params: WindParams, duration: float, dt: float = 0.01, height: float = 10.0,
                velocity_ned=(0.0, 0.0, 0.0), seed: int = 0, chunk: int = 100_000) -> np.ndarray:
    """The wind (N, 3 NED m/s) every ``dt`` s for ``duration`` s at a vehicle ``height`` m above home moving at
    ``velocity_ned``: :func:`wind_step`, the kernel the simulator runs, for the turbulence's statistics."""
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))
    prm, st = pack_wind(params, rng)
    x = np.zeros(16)
    x[2] = -height
    x[3:6] = velocity_ned
    dpar = np.zeros(W_NP)
    n = int(round(duration / dt))
    out = np.empty((n, 3))
    noise = np.empty((chunk, WIND_NOISE_PER_STEP))
    for a in range(0, n, chunk):
        b = min(n, a + chunk)
        rng.standard_normal(out=noise[:b - a])
        _record(prm, st, noise[:b - a], dt, x, dpar, out[a:b])
    return out
