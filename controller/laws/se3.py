"""Geometric tracking control on SE(3): the baseline of Lee, Leok & McClamroch (CDC 2010).

T. Lee, M. Leok, N. H. McClamroch, "Geometric tracking control of a quadrotor
UAV on SE(3)", 49th IEEE Conference on Decision and Control, 2010 ("Lee"
below; its position-controlled flight mode is what is implemented).

Lee's model is the one of :mod:`controller.math.mrp` and eq. (5) of Wang & Su:
earth frame with ``e3`` pointing down, gravity ``+m g e3``, thrust force
``-f R e3`` with ``R`` body-to-earth (here ``R = C(sigma)^T``), body FRD. So the
law is used without sign changes:

- position errors ``e_x = x - x_d``, ``e_v = v - v_d``;
- ``A = -k_x e_x - k_v e_v - m g e3 + m a_d``, thrust ``f = -A . R e3``,
  desired axis ``b3d = -A / |A|``, heading
  ``b1d = [cos yaw_d, sin yaw_d, 0]``, ``b2d = b3d x b1d / |b3d x b1d|``,
  ``R_d = [b2d x b3d, b2d, b3d]``;
- ``e_R = 1/2 vee(R_d^T R - R^T R_d)``, ``e_W = W - R^T R_d W_d``;
- ``M = -k_R e_R - k_W e_W + W x J W - J (hat(W) R^T R_d W_d - R^T R_d dW_d)``.

``W_d``, ``dW_d`` come from differential flatness: ``hat(W_d) = R_d^T dR_d``,
``hat(dW_d) = R_d^T ddR_d - hat(W_d)^2``, with ``dR_d``, ``ddR_d`` obtained
analytically from ``A`` and its derivatives ``dA = -k_x e_v - k_v e_v_dot + m
jerk_d``, ``ddA = -k_x e_v_dot - k_v e_v_ddot + m snap_d`` and the yaw rate and
acceleration of the reference. The state holds no acceleration or jerk:

- ``e_v_dot``: by default (``accel="measured"``) the backward difference of the
  measured velocity over the control period, so ``W_d`` is the rate of the
  actual ``R_d(t)`` as in Lee; ``accel="model"`` uses the nominal model with
  the commanded thrust, ``a = g e3 - f R e3 / m``, which is biased by any
  unmodelled force (a constant force then gives 2.7x Lee's static error
  ``F / (m k_x)``; measured under the paper's disturbance with m0 = 0.9 m,
  t >= 10 s: model 0.040/0.035/0.074 m, measured 0.013/0.019/0.075 m);
- ``e_v_ddot`` from the nominal model, ``j = -(f_dot R e3 + f R hat(W) e3) / m``
  (zero at any equilibrium, so unbiased there); ``dW_d`` is an estimate.

On the reference all of these are exact. Dropping the feedback derivatives
(reference-only flatness) leaves the horizontal loop with
almost no damping (linearised poles at -0.03 +- 4.5j with the 50 ms torque lag)
and Lee's gains then limit-cycle under the paper's disturbance.

Departures from Lee 2010, one line each:

- ``m`` and ``J`` are the controller's nominal ``m0``, ``J0`` (the true ones are
  unknown to it); ``k_x``, ``k_v`` are given per unit mass and multiplied by ``m0``.
- The feedback ``-(k_x e_x + k_v e_v)`` is written ``k_v (v_c - e_v)`` with
  ``v_c = -(k_x / k_v) e_x`` bounded in norm by ``v_max`` (3 m/s) and the result
  by ``m a_max`` (``a_max = 6 m/s^2``): unbounded, Lee's gains ask for
  ~70 m/s^2 at the paper's [2, 3, 2] m initial error, the tilt overshoots past 90 deg with the thrust
  saturated and the vehicle tumbles; with only the ``a_max`` bound it rings for
  ~30 s. Inside both bounds the law is Lee's. The bounds' derivatives enter
  ``dA`` exactly and ``ddA`` without their curvature term (transient only).
- The commands are clipped to the nominal actuator limits (thrust in
  ``[0, thrust_max]``, torque per axis in ``[-torque_max, torque_max]``).
- ``b3d x b1d`` is guarded against ``b3d`` parallel to ``b1d`` (then the
  previous ``b1`` axis keeps the heading); Lee's law is undefined there.

There is no observer and no integrator: :meth:`GeometricSE3.diagnostics`
reports zeros for ``dist_accel_ned`` and ``dist_rot``.

Default gains: Lee's ``k_x = 16 m``, ``k_v = 5.6 m`` (per unit mass here:
16 1/s^2, 5.6 1/s). Lee's ``k_R = 8.81``, ``k_W = 2.54`` are for his
``J = diag(0.0820, 0.0845, 0.1377) kg m^2``; ours is ``diag(0.08, 0.08, 0.14)``,
so both are scaled by the inertia ratio ``tr J / tr J_Lee = 0.30 / 0.3042``,
which keeps the attitude loop's natural frequency ``sqrt(k_R / J)`` and damping
``k_W / (2 sqrt(k_R J))`` of the average axis: ``k_R = 8.69``, ``k_W = 2.50``.
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass

import numpy as np
from numba import njit

from controller.math import mrp
from controller.laws.base import Controller, Diagnostics
from controller.params import param
from controller.math.vec3 import cross, dot, mtm, mv
from controller.model.vehicle import VehicleModel

__all__ = ["SE3Gains", "GeometricSE3"]

_LEE_INERTIA_TRACE = 0.0820 + 0.0845 + 0.1377  # kg m^2, Lee 2010, numerical example
_OUR_INERTIA_TRACE = 0.08 + 0.08 + 0.14  # kg m^2, Wang & Su Section VI
_J_SCALE = _OUR_INERTIA_TRACE / _LEE_INERTIA_TRACE


@dataclass(frozen=True)
class SE3Gains:
    """Gains of the geometric SE(3) tracking law (Lee 2010's thrust and moment laws)."""

    kx: float = param(16.0, "SE3_KX", 0.0, 200.0, "1/s^2", "position gain per unit mass (k_x / m)")  # 1/s^2
    kv: float = param(5.6, "SE3_KV", 0.0, 100.0, "1/s", "velocity gain per unit mass (k_v / m)")  # 1/s
    kR: float = param(
        round(8.81 * _J_SCALE, 2), "SE3_KR", 0.0, 100.0, "N m", "attitude gain k_R"
    )  # N m (per unit of e_R)
    kW: float = param(
        round(2.54 * _J_SCALE, 2), "SE3_KW", 0.0, 50.0, "N m s/rad", "angular-rate gain k_W"
    )  # N m s/rad
    vmax: float = param(
        3.0, "SE3_VMAX", 0.1, 30.0, "m/s", "bound on the velocity command (k_x / k_v) |e_x|"
    )  # m/s
    amax: float = param(
        6.0, "SE3_AMAX", 0.1, 50.0, "m/s^2", "bound on the feedback acceleration |k_x e_x + k_v e_v| / m"
    )  # m/s^2


# Indices of the parameter vector handed to the kernel.
(_P_KX, _P_KV, _P_KR, _P_KW, _P_VMAX, _P_AMAX, _P_M, _P_JX, _P_JY, _P_JZ, _P_G, _P_TMAX, _P_QMAX,
 _P_ACCEL, _P_DT) = range(15)
_P_SIZE = 15

# Layout of the kernel's output vector.
_O_THRUST = 0
_O_TORQUE = slice(1, 4)
_O_SIGMA_D = slice(4, 7)
_O_OMEGA_D = slice(7, 10)
_O_B1 = slice(10, 13)  # the last desired b1 axis (kept for the b3d || b1d guard)
_O_VPREV = slice(13, 16)  # velocity at the previous update, m/s, NED
_O_TPREV = 16  # time of the previous update, s
_O_INIT = 17  # 1 after the first update
_O_SIZE = 18


@njit(cache=True)
def _unit_and_derivatives(v, dv, ddv):
    """``u = v/|v|`` and its first two time derivatives, given those of ``v``."""
    n = math.sqrt(dot(v, v))
    u = v / n
    dn = dot(u, dv)
    du = (dv - u * dn) / n
    ddn = dot(du, dv) + dot(u, ddv)
    ddu = (ddv - 2.0 * du * dn - u * ddn) / n
    return u, du, ddu


@njit(cache=True)
def _clip_norm(u, c):
    """``u`` scaled down to norm ``c`` when longer."""
    n = math.sqrt(dot(u, u))
    if n > c:
        return u * (c / n)
    return u.copy()


@njit(cache=True)
def _clip_norm_rate(u, du, c):
    """Rate of :func:`_clip_norm` along ``du`` (its Jacobian applied to ``du``).

    Also used for the second derivative, where it drops the curvature term of
    the clip (nonzero only while the bound is active, i.e. in a transient).
    """
    n = math.sqrt(dot(u, u))
    if n > c:
        uh = u / n
        return (c / n) * (du - uh * dot(uh, du))
    return du.copy()


@njit(cache=True)
def _vee_skew_part(S):
    """``vee((S - S^T) / 2)``: the axial vector of the skew part of ``S``."""
    out = np.empty(3)
    out[0] = 0.5 * (S[2, 1] - S[1, 2])
    out[1] = 0.5 * (S[0, 2] - S[2, 0])
    out[2] = 0.5 * (S[1, 0] - S[0, 1])
    return out


@njit(cache=True)
def _vee(S):
    out = np.empty(3)
    out[0] = S[2, 1]
    out[1] = S[0, 2]
    out[2] = S[1, 0]
    return out


@njit(cache=True)
def _lee_moment(R, Rd, Wd, dWd, w, p, out):
    """Lee's attitude errors and moment into ``out[1:4]``, clipped: ``e_R = vee_skew(Rd^T R)``, ``e_W = W - R^T Rd W_d``."""
    J = p[_P_JX : _P_JZ + 1]
    eR = _vee_skew_part(mtm(Rd, R))
    RtRd = mtm(R, Rd)
    wd_body = mv(RtRd, Wd)
    dwd_body = mv(RtRd, dWd)
    eW = w - wd_body
    Jw = np.empty(3)
    for i in range(3):
        Jw[i] = J[i] * w[i]
    c = cross(w, wd_body) - dwd_body
    M = -p[_P_KR] * eR - p[_P_KW] * eW + cross(w, Jw)
    for i in range(3):
        M[i] -= J[i] * c[i]
    qmax = p[_P_QMAX]
    for i in range(3):
        out[1 + i] = min(max(M[i], -qmax), qmax)


@njit(cache=True)
def _se3_attitude(x, sd, wd, thrust, p, out):
    """Lee's moment on an attitude setpoint (``sigma_d``, body rate ``omega_d``, thrust N): no position loop."""
    R = mrp.body_to_earth(x[6:9])
    Rd = mrp.body_to_earth(sd)
    out[0] = min(max(thrust, 0.0), p[_P_TMAX])
    _lee_moment(R, Rd, wd, np.zeros(3), x[9:12].copy(), p, out)
    out[4:7] = sd
    out[7:10] = wd


@njit(cache=True)
def _se3_update(t, x, ref, p, out):
    """One update of Lee's law; writes thrust, torque, sigma_d, omega_d, b1 into ``out``."""
    m = p[_P_M]
    g = p[_P_G]
    kx = p[_P_KX] * m
    kv = p[_P_KV] * m

    pos = x[0:3]
    vel = x[3:6]
    sigma = x[6:9]
    w = x[9:12].copy()
    R = mrp.body_to_earth(sigma)

    ex = pos - ref[0:3]
    ev = vel - ref[3:6]
    e3 = np.zeros(3)
    e3[2] = 1.0

    # Lee: A = -kx ex - kv ev - m g e3 + m a_d (feedback bounded, see the module
    # docstring), f = -A . R e3, and the first two derivatives of A for W_d, dW_d.
    Re3 = R[:, 2].copy()
    Re3_dot = mv(R, cross(w, e3))
    if kv > 0.0:
        c1 = kx / kv
    else:
        c1 = 0.0
    vc = _clip_norm(-c1 * ex, p[_P_VMAX])
    afb = _clip_norm(kv * (vc - ev), m * p[_P_AMAX])
    if kv == 0.0:
        afb = _clip_norm(-kx * ex, m * p[_P_AMAX])
    A = afb - m * g * e3 + m * ref[6:9]
    f = min(max(-dot(A, Re3), 0.0), p[_P_TMAX])

    # Acceleration and jerk errors from the nominal model with the commanded thrust:
    # ev_dot = g e3 - f R e3 / m - a_d, ev_ddot = -(f_dot R e3 + f R (w x e3)) / m - j_d.
    ev_dot = g * e3 - (f / m) * Re3 - ref[6:9]
    if p[_P_ACCEL] > 0.0 and out[_O_INIT] > 0.0:
        h = t - out[_O_TPREV]
        if h > 0.0 and h <= 10.0 * p[_P_DT]:  # measured: backward difference of the velocity
            ev_dot = (vel - out[13:16]) / h - ref[6:9]
    out[13:16] = vel
    out[_O_TPREV] = t
    out[_O_INIT] = 1.0
    if kv > 0.0:
        dvc = _clip_norm_rate(-c1 * ex, -c1 * ev, p[_P_VMAX])
        dafb = _clip_norm_rate(kv * (vc - ev), kv * (dvc - ev_dot), m * p[_P_AMAX])
    else:
        dafb = _clip_norm_rate(-kx * ex, -kx * ev, m * p[_P_AMAX])
    dA = dafb + m * ref[9:12]
    f_dot = -(dot(dA, Re3) + dot(A, Re3_dot))
    if f <= 0.0 or f >= p[_P_TMAX]:
        f_dot = 0.0
    ev_ddot = -(f_dot * Re3 + f * Re3_dot) / m - ref[9:12]
    if kv > 0.0:
        ddvc = _clip_norm_rate(-c1 * ex, -c1 * ev_dot, p[_P_VMAX])
        ddafb = _clip_norm_rate(kv * (vc - ev), kv * (ddvc - ev_ddot), m * p[_P_AMAX])
    else:
        ddafb = _clip_norm_rate(-kx * ex, -kx * ev_dot, m * p[_P_AMAX])
    ddA = ddafb + m * ref[12:15]

    # Desired frame: b3d = -A/|A| and its derivatives.
    nA = math.sqrt(dot(A, A))
    if nA < 1e-9:  # free fall demanded: keep the current axis
        A = -m * g * Re3
        dA = np.zeros(3)
        ddA = np.zeros(3)
    u, du, ddu = _unit_and_derivatives(A, dA, ddA)
    b3 = -u
    db3 = -du
    ddb3 = -ddu

    yaw = ref[15]
    dyaw = ref[16]
    ddyaw = ref[17]
    cy = math.cos(yaw)
    sy = math.sin(yaw)
    b1d = np.array([cy, sy, 0.0])
    db1d = np.array([-sy * dyaw, cy * dyaw, 0.0])
    ddb1d = np.array([-cy * dyaw * dyaw - sy * ddyaw, -sy * dyaw * dyaw + cy * ddyaw, 0.0])

    C = cross(b3, b1d)
    if dot(C, C) < 1e-8:  # b3d along the heading: use the previous b1 instead (guard)
        b1d = out[10:13].copy()
        db1d = np.zeros(3)
        ddb1d = np.zeros(3)
        C = cross(b3, b1d)
    dC = cross(db3, b1d) + cross(b3, db1d)
    ddC = cross(ddb3, b1d) + 2.0 * cross(db3, db1d) + cross(b3, ddb1d)
    b2, db2, ddb2 = _unit_and_derivatives(C, dC, ddC)
    b1 = cross(b2, b3)
    db1 = cross(db2, b3) + cross(b2, db3)
    ddb1 = cross(ddb2, b3) + 2.0 * cross(db2, db3) + cross(b2, ddb3)

    Rd = np.empty((3, 3))
    dRd = np.empty((3, 3))
    ddRd = np.empty((3, 3))
    for i in range(3):
        Rd[i, 0] = b1[i]
        Rd[i, 1] = b2[i]
        Rd[i, 2] = b3[i]
        dRd[i, 0] = db1[i]
        dRd[i, 1] = db2[i]
        dRd[i, 2] = db3[i]
        ddRd[i, 0] = ddb1[i]
        ddRd[i, 1] = ddb2[i]
        ddRd[i, 2] = ddb3[i]

    # Flatness: hat(W_d) = Rd^T dRd, hat(dW_d) = Rd^T ddRd - hat(W_d)^2.
    # Flatness: hat(W_d) = Rd^T dRd, hat(dW_d) = Rd^T ddRd - hat(W_d)^2 (skew parts taken,
    # the matrices are skew up to rounding). hat(W)^2 = W W^T - |W|^2 I is symmetric,
    # so it drops out of the skew part: dW_d = vee_skew(Rd^T ddRd).
    Wd = _vee_skew_part(mtm(Rd, dRd))
    dWd = _vee_skew_part(mtm(Rd, ddRd))

    out[0] = f
    _lee_moment(R, Rd, Wd, dWd, w, p, out)
    sd = mrp.from_dcm(Rd)
    out[4:7] = sd
    out[7:10] = Wd
    out[10:13] = b1


class GeometricSE3(Controller):
    """Lee, Leok & McClamroch (2010) geometric tracking on SE(3), as a numba kernel.

    Parameters
    ----------
    nominal : VehicleModel
        The controller's model: ``m0``, ``J0``, gravity and actuator limits.
    gains : SE3Gains
        ``k_x``, ``k_v`` (per unit mass), ``k_R``, ``k_W``.
    dt : float
        Control period, s: a velocity difference over more than ``10 dt``
        (a pause, a restart) is not used as an acceleration.
    accel : {"measured", "model"}
        Where the acceleration error ``e_v_dot`` in ``dA`` comes from (see the
        module docstring). ``"measured"`` (default): backward difference of
        the measured velocity between updates (the nominal model on the first
        update). ``"model"``: the nominal model with the commanded thrust.
    """

    name = "se3"

    def __init__(
        self,
        nominal: VehicleModel,
        gains: SE3Gains = SE3Gains(),
        dt: float = 0.002,
        *,
        accel: str = "measured",
    ) -> None:
        if not dt > 0:
            raise ValueError("dt must be positive")
        if accel not in ("measured", "model"):
            raise ValueError(f"accel must be 'measured' or 'model', not {accel!r}")
        self.accel = accel
        self.nominal = nominal
        self.dt = float(dt)
        self._p = np.zeros(_P_SIZE)
        self._p[_P_M] = nominal.mass
        self._p[_P_JX : _P_JZ + 1] = nominal.inertia_diag
        self._p[_P_G] = nominal.gravity
        self._p[_P_TMAX] = nominal.thrust_max
        self._p[_P_QMAX] = nominal.torque_max
        self._p[_P_ACCEL] = 1.0 if accel == "measured" else 0.0
        self._p[_P_DT] = self.dt
        self._out = np.zeros(_O_SIZE)
        self.set_gains(gains)
        self.reset(0.0, np.zeros(16))

    @property
    def gains(self) -> SE3Gains:
        return self._gains

    def set_gains(self, gains: SE3Gains) -> None:
        if not isinstance(gains, SE3Gains):
            raise TypeError("gains must be SE3Gains")
        vals = astuple(gains)
        if not all(math.isfinite(v) and v >= 0 for v in vals):
            raise ValueError("SE(3) gains must be finite and non-negative")
        self._gains = gains
        self._p[_P_KX : _P_AMAX + 1] = vals

    def reset(self, t: float, x: np.ndarray) -> None:
        self._out[:] = 0.0
        R = mrp.body_to_earth(np.ascontiguousarray(x[6:9], dtype=np.float64))
        self._out[_O_B1] = R[:, 0]  # heading fallback for the b3d || b1d guard
        self._out[_O_SIGMA_D] = x[6:9]

    def update(self, t: float, x: np.ndarray, ref: np.ndarray) -> tuple[float, np.ndarray]:
        out = self._out
        _se3_update(float(t), x, ref, self._p, out)
        return float(out[0]), out[1:4].copy()

    def update_attitude(self, t: float, x: np.ndarray, sigma_d, omega_d_body, thrust: float):
        """Lee's attitude controller alone (the moment law of :func:`_lee_moment`) on the setpoint."""
        out = self._out
        _se3_attitude(np.ascontiguousarray(x, dtype=np.float64), np.asarray(sigma_d, dtype=np.float64),
                      np.asarray(omega_d_body, dtype=np.float64), float(thrust), self._p, out)
        return float(out[0]), out[1:4].copy()

    def diagnostics(self) -> Diagnostics:
        return Diagnostics(
            dist_accel_ned=np.zeros(3),  # no observer in Lee's law
            dist_rot=np.zeros(3),
            sigma_d=self._out[_O_SIGMA_D].copy(),
            omega_d_body=self._out[_O_OMEGA_D].copy(),
        )
