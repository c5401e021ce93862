"""Adaptive backstepping with a constant-force estimate: a RECONSTRUCTION of reference [19].

[19] D. Cabecinhas, R. Cunha, C. Silvestre, "A nonlinear quadrotor trajectory
tracking controller with disturbance rejection", Control Engineering Practice
26 (2014) 1-10: the baseline of Wang & Su's Table I. No public text or code of
[19] was found, so this is NOT that paper's law: it is a law of the shape [19]
is known to have (shared/paper/NOTES.md), derived here from a Lyapunov
function, with gains chosen for this vehicle. Treat its numbers as "an
adaptive backstepping baseline", not as a reproduction of [19].

Model (eq. 5 of Wang & Su, NED, ``R = C(sigma)^T``)::

    m v_dot = m g e3 - T R e3 + b,   b a constant unknown force (N, NED).

1. Saturated position feedback. ``e_p = xi - xi_d``, ``e_v = v - v_d``,
   ``s(e_p) = e_p / sqrt(1 + |e_p|^2 / l^2)`` (``|s| < l``, the gradient of
   ``l^2 (sqrt(1 + |e_p|^2 / l^2) - 1)``). Desired thrust vector (``T R e3``)::

       F = m0 (g e3 - a_d + k_p s(e_p) + k_v e_v) + b_hat.

2. Gradient (adaptive) estimate of ``b`` with projection onto ``|b_hat| <= b_max``::

       b_hat_dot = gamma m0 y,   y = e_v + c s(e_p),

   which cancels the ``b~`` term of ``V1 = k_p l^2 (sqrt(1 + |e_p|^2/l^2) - 1)
   + |e_v|^2 / 2 + c s . e_v + |b~|^2 / (2 gamma m0^2)`` (the cross term
   ``c s . e_v`` makes ``e_p -> 0``, not only ``e_v -> 0``). With ``m0 != m``
   the mass error ``(m - m0) g e3`` is a constant force too and is estimated.

3. Thrust-vector backstepping. ``T = F . R e3`` (clipped to the actuator),
   ``r3d = F / |F|``, ``r = R^T r3d`` (desired thrust axis in body axes).
   With ``V2 = k_c (1 - e3 . r)``, the angular-rate command::

       omega_c,xy = [ k_r (e3 x r) + R^T (r3d x r3d_dot) + |F| / (m0 k_c) (e3 x R^T y) ]_xy

   gives, for the nominal model and a constant ``b``,
   ``d/dt (V1 + V2) <= -(k_v - c) |e_v|^2 - c k_p |s|^2 - c k_v s . e_v
   - k_c k_r |e3 x r|^2`` (negative definite for ``c`` small enough): the
   last term of ``omega_c`` cancels the coupling ``y . (F - T R e3) / m0``
   left in ``V1_dot``. ``r3d_dot`` comes from
   ``F_dot`` with the reference jerk and the nominal closed-loop
   ``e_v_dot = -(k_p s + k_v e_v) + (F - T R e3) / m0``. Heading:
   ``omega_c,z`` from ``yaw_dot = yaw_rate_d + k_psi (yaw_d - yaw)`` through
   the ZYX Euler-rate relation.

4. Inner rate loop (the torque level, a departure from a kinematic
   rate-input design)::

       tau = J0 (k_w (omega_c - omega) + omega_c_dot) + omega x J0 omega,

   ``omega_c_dot`` a backward difference of ``omega_c`` over the control
   period (zero on the first update). The commands are clipped to the nominal
   actuator limits; the 50 ms actuator lags are not compensated.

Diagnostics: ``dist_accel_ned = b_hat / m0`` (m/s^2); ``dist_rot`` is zero
(no rotational estimate); ``sigma_d`` is the attitude with body z along
``r3d`` and the reference heading; ``omega_d_body = omega_c``.

Gains (defaults, chosen for m = 4 kg, J = diag(0.08, 0.08, 0.14), 50 ms
actuator lags, 500 Hz): ``k_p = 4 1/s^2``, ``l = 1 m`` (feedback bounded by
``k_p l = 4 m/s^2``), ``k_v = 3 1/s``, ``c = 0.5 1/s``, ``gamma = 2 1/s``,
``b_max = 20 N``, ``k_r = 5 1/s``, ``k_c = 20 m^2/s^2``, ``k_psi = 2 1/s``,
``k_w = 20 1/s`` (rate loop with the 50 ms lag: ``omega_n = 20 rad/s``,
damping 0.5).
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass

import numpy as np
from numba import njit

from controller.math import mrp
from controller.laws.base import Controller, Diagnostics
from controller.params import param
from controller.math.vec3 import cross, dot, mtm, mtv, mv
from controller.model.vehicle import VehicleModel

__all__ = ["BacksteppingGains", "AdaptiveBackstepping"]


@dataclass(frozen=True)
class BacksteppingGains:
    """Gains of the adaptive backstepping baseline (reconstruction of [19])."""

    kp: float = param(4.0, "AB_KP", 0.0, 100.0, "1/s^2", "saturated position gain")  # 1/s^2
    lsat: float = param(1.0, "AB_LSAT", 0.01, 100.0, "m", "position-error saturation level")  # m
    kv: float = param(3.0, "AB_KV", 0.0, 100.0, "1/s", "velocity gain")  # 1/s
    c: float = param(0.5, "AB_C", 0.0, 10.0, "1/s", "weight of s(e_p) in y = e_v + c s(e_p)")  # 1/s
    gamma: float = param(2.0, "AB_GAMMA", 0.0, 100.0, "1/s", "adaptation gain")  # 1/s
    bmax: float = param(20.0, "AB_BMAX", 0.0, 1000.0, "N", "bound of the force estimate")  # N
    kr: float = param(5.0, "AB_KR", 0.0, 100.0, "1/s", "thrust-axis gain")  # 1/s
    kc: float = param(20.0, "AB_KC", 0.1, 1000.0, "m^2/s^2", "Lyapunov weight of the thrust axis")  # m^2/s^2
    kpsi: float = param(2.0, "AB_KPSI", 0.0, 100.0, "1/s", "heading gain")  # 1/s
    kw: float = param(20.0, "AB_KW", 0.0, 500.0, "1/s", "rate-loop gain")  # 1/s


# Parameter vector of the kernel.
(_P_KP, _P_L, _P_KV, _P_C, _P_GAMMA, _P_BMAX, _P_KR, _P_KC, _P_KPSI, _P_KW,
 _P_M, _P_JX, _P_JY, _P_JZ, _P_G, _P_TMAX, _P_QMAX, _P_DT) = range(18)
_P_SIZE = 18

# Internal state of the kernel.
_S_BHAT = slice(0, 3)  # force estimate, N, NED
_S_WC = slice(3, 6)  # last rate command, rad/s, body
_S_T = 6  # time of the last update, s
_S_INIT = 7  # 1 after the first update
_S_SIZE = 8

# Output vector of the kernel.
_O_THRUST = 0
_O_TORQUE = slice(1, 4)
_O_SIGMA_D = slice(4, 7)
_O_WC = slice(7, 10)
_O_SIZE = 10


@njit(cache=True)
def _rate_loop(wc, w, s, h, p):
    """Section 4's inner loop: ``tau = J0 (k_w (omega_c - omega) + omega_c_dot) + omega x J0 omega``, clipped."""
    J = p[_P_JX : _P_JZ + 1]
    if s[_S_INIT] > 0.0:
        wc_dot = (wc - s[_S_WC]) / h
    else:
        wc_dot = np.zeros(3)
    tau = np.empty(3)
    Jw = np.empty(3)
    for i in range(3):
        Jw[i] = J[i] * w[i]
    gyro = cross(w, Jw)
    qmax = p[_P_QMAX]
    for i in range(3):
        ti = J[i] * (p[_P_KW] * (wc[i] - w[i]) + wc_dot[i]) + gyro[i]
        tau[i] = min(max(ti, -qmax), qmax)
    return tau


@njit(cache=True)
def _ab_attitude(t, x, sd, wd, thrust, p, s, out):
    """An attitude setpoint into the rate loop: ``omega_c = R^T R_d omega_d - k_r vee_skew(R_d^T R)``."""
    h = p[_P_DT]
    if s[_S_INIT] > 0.0 and 0.0 < t - s[_S_T] <= 10.0 * p[_P_DT]:
        h = t - s[_S_T]
    w = x[9:12].copy()
    R = mrp.body_to_earth(x[6:9])
    Rd = mrp.body_to_earth(sd)
    Se = mtm(Rd, R)
    eR = np.array([0.5 * (Se[2, 1] - Se[1, 2]), 0.5 * (Se[0, 2] - Se[2, 0]), 0.5 * (Se[1, 0] - Se[0, 1])])
    wc = mv(mtm(R, Rd), wd) - p[_P_KR] * eR
    tau = _rate_loop(wc, w, s, h, p)
    s[3:6] = wc
    s[_S_T] = t
    s[_S_INIT] = 1.0
    out[0] = min(max(thrust, 0.0), p[_P_TMAX])
    out[1:4] = tau
    out[4:7] = sd
    out[7:10] = wc


@njit(cache=True)
def _ab_update(t, x, ref, p, s, out):
    """One update of the adaptive backstepping law; advances the state ``s``."""
    m = p[_P_M]
    g = p[_P_G]
    kp = p[_P_KP]
    l2 = p[_P_L] * p[_P_L]
    kv = p[_P_KV]
    c = p[_P_C]
    gam = p[_P_GAMMA]
    bmax = p[_P_BMAX]

    # Step of the estimator and of the rate-command difference.
    h = p[_P_DT]
    if s[_S_INIT] > 0.0:
        dt_meas = t - s[_S_T]
        if dt_meas > 0.0 and dt_meas <= 10.0 * p[_P_DT]:
            h = dt_meas

    w = x[9:12].copy()
    R = mrp.body_to_earth(x[6:9])
    r3 = R[:, 2].copy()
    e3 = np.zeros(3)
    e3[2] = 1.0

    ep = x[0:3] - ref[0:3]
    ev = x[3:6] - ref[3:6]
    den = math.sqrt(1.0 + dot(ep, ep) / l2)
    sat = ep / den
    y = ev + c * sat
    bhat = s[_S_BHAT].copy()

    # 1. Desired thrust vector F (= T R e3) and thrust.
    F = m * (g * e3 - ref[6:9] + kp * sat + kv * ev) + bhat
    T = min(max(dot(F, r3), 0.0), p[_P_TMAX])
    nF = math.sqrt(dot(F, F))
    if nF < 1e-6:  # free fall demanded: hold the current axis
        r3d = r3.copy()
        nF = 1e-6
    else:
        r3d = F / nF

    # 2. Gradient estimate with projection onto |b_hat| <= b_max.
    bdot = gam * m * y
    nb = math.sqrt(dot(bhat, bhat))
    if nb >= bmax and nb > 0.0:
        radial = dot(bdot, bhat) / nb
        if radial > 0.0:
            bdot = bdot - (radial / nb) * bhat

    # 3. r3d_dot from F_dot (reference jerk, nominal closed-loop e_v_dot).
    ev_dot = -(kp * sat + kv * ev) + (F - T * r3) / m
    dsat = ev / den - ep * (dot(ep, ev) / (l2 * den * den * den))
    F_dot = m * (-ref[9:12] + kp * dsat + kv * ev_dot) + bdot
    r3d_dot = (F_dot - r3d * dot(r3d, F_dot)) / nF

    rb = mtv(R, r3d)
    yb = mtv(R, y)
    wff = mtv(R, cross(r3d, r3d_dot))
    wc = p[_P_KR] * cross(e3, rb) + wff + (nF / (m * p[_P_KC])) * cross(e3, yb)

    # Heading: yaw_dot command through the ZYX Euler rates, r = (psi_dot cos(th) - q sin(phi)) / cos(phi).
    phi = math.atan2(R[2, 1], R[2, 2])
    th = -math.asin(min(1.0, max(-1.0, R[2, 0])))
    psi = math.atan2(R[1, 0], R[0, 0])
    epsi = ref[15] - psi
    epsi = math.atan2(math.sin(epsi), math.cos(epsi))
    psi_dot = ref[16] + p[_P_KPSI] * epsi
    cphi = math.cos(phi)
    if abs(cphi) < 0.2:  # guard near 90 deg roll
        cphi = 0.2 if cphi >= 0.0 else -0.2
    wc[2] = (psi_dot * math.cos(th) - wc[1] * math.sin(phi)) / cphi

    # 4. Rate loop.
    tau = _rate_loop(wc, w, s, h, p)

    # Advance the estimator (explicit Euler over the control period) and project.
    bnew = bhat + h * bdot
    nb = math.sqrt(dot(bnew, bnew))
    if nb > bmax:
        bnew = bnew * (bmax / nb)
    s[0:3] = bnew
    s[3:6] = wc
    s[_S_T] = t
    s[_S_INIT] = 1.0

    # Desired attitude for the diagnostics: body z along r3d, heading yaw_d.
    cy = math.cos(ref[15])
    sy = math.sin(ref[15])
    b1d = np.array([cy, sy, 0.0])
    b2 = cross(r3d, b1d)
    nb2 = math.sqrt(dot(b2, b2))
    if nb2 < 1e-6:
        b2 = R[:, 1].copy()
    else:
        b2 = b2 / nb2
    b1 = cross(b2, r3d)
    Rd = np.empty((3, 3))
    for i in range(3):
        Rd[i, 0] = b1[i]
        Rd[i, 1] = b2[i]
        Rd[i, 2] = r3d[i]

    out[0] = T
    out[1:4] = tau
    out[4:7] = mrp.from_dcm(Rd)
    out[7:10] = wc


class AdaptiveBackstepping(Controller):
    """Adaptive backstepping baseline, a reconstruction of [19] (see the module docstring).

    Parameters
    ----------
    nominal : VehicleModel
        The controller's model: ``m0``, ``J0``, gravity and actuator limits.
    gains : BacksteppingGains
        See :class:`BacksteppingGains`.
    dt : float
        Control period, s: the estimator's Euler step and the rate-command
        difference step when the update times do not give one.
    """

    name = "backstepping"

    def __init__(
        self, nominal: VehicleModel, gains: BacksteppingGains = BacksteppingGains(), dt: float = 0.002
    ) -> None:
        if not dt > 0:
            raise ValueError("dt must be positive")
        self.nominal = nominal
        self.dt = float(dt)
        self._p = np.zeros(_P_SIZE)
        self._p[_P_M] = nominal.mass
        self._p[_P_JX : _P_JZ + 1] = nominal.inertia_diag
        self._p[_P_G] = nominal.gravity
        self._p[_P_TMAX] = nominal.thrust_max
        self._p[_P_QMAX] = nominal.torque_max
        self._p[_P_DT] = self.dt
        self._s = np.zeros(_S_SIZE)
        self._out = np.zeros(_O_SIZE)
        self.set_gains(gains)
        self.reset(0.0, np.zeros(16))

    @property
    def gains(self) -> BacksteppingGains:
        return self._gains

    def set_gains(self, gains: BacksteppingGains) -> None:
        if not isinstance(gains, BacksteppingGains):
            raise TypeError("gains must be BacksteppingGains")
        vals = astuple(gains)
        if not all(math.isfinite(v) and v >= 0 for v in vals):
            raise ValueError("backstepping gains must be finite and non-negative")
        if gains.lsat <= 0 or gains.kc <= 0:
            raise ValueError("lsat and kc must be positive")
        self._gains = gains
        self._p[_P_KP : _P_KW + 1] = vals

    def reset(self, t: float, x: np.ndarray) -> None:
        self._s[:] = 0.0
        self._s[_S_T] = t
        self._out[:] = 0.0
        self._out[_O_SIGMA_D] = x[6:9]

    def update(self, t: float, x: np.ndarray, ref: np.ndarray) -> tuple[float, np.ndarray]:
        out = self._out
        _ab_update(float(t), x, ref, self._p, self._s, out)
        return float(out[0]), out[1:4].copy()

    def update_attitude(self, t: float, x: np.ndarray, sigma_d, omega_d_body, thrust: float):
        """The inner rate loop (section 4) on an attitude setpoint, the position loop and estimate frozen."""
        out = self._out
        _ab_attitude(float(t), np.ascontiguousarray(x, dtype=np.float64), np.asarray(sigma_d, dtype=np.float64),
                     np.asarray(omega_d_body, dtype=np.float64), float(thrust), self._p, self._s, out)
        return float(out[0]), out[1:4].copy()

    @property
    def force_estimate_ned(self) -> np.ndarray:
        """The adaptive estimate ``b_hat`` of the constant force, N, NED."""
        return self._s[_S_BHAT].copy()

    def diagnostics(self) -> Diagnostics:
        return Diagnostics(
            dist_accel_ned=self._s[_S_BHAT] / self._p[_P_M],
            dist_rot=np.zeros(3),  # no rotational estimate
            sigma_d=self._out[_O_SIGMA_D].copy(),
            omega_d_body=self._out[_O_WC].copy(),
        )
