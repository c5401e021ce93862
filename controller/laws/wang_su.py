"""The hierarchical disturbance-rejection controller of Wang & Su (2015), Section IV.

Translational loop (Section IV-A): linear ESO (26) on ``v~``, backstepping
errors (29), bounded thrust vector (30) with the auxiliary observer (31);
its derivatives (34)-(35) give ``delta_dot``, ``delta_ddot`` for Theorem 1
(:mod:`controller.laws.desired_attitude`), which turns ``delta = R_d e3 T_d``
into ``T_d``, ``sigma_d``, ``omega_d``, ``omega_d_dot``; the reference heading
enters as a torsion about the thrust axis (``desired_attitude_heading``,
departure: the paper fixes ``sigma_d3 = 0``; at heading 0 it is Theorem 1 exactly).

Rotational loop (Section IV-B): attitude error ``C(sigma~) = R^T R_d``
(eq. 7 with ``R = C^T``: ``sigma~ = sigma (+) (-sigma_d)``, then the shadow
set), ``w~ = w - C(sigma~) w_d`` (so that ``sigma~_dot = G(sigma~) w~``,
Lemma 1), ESO (39) in the consistent form of NOTES.md, errors (42) with
``sigma~_dot'`` read as ``eps1 sigma~_dot``, bounded torque (43)/(45) with the
auxiliary observer (44).

Two variants (``shared/paper/NOTES.md``):

``"paper"``
    As printed, typos fixed: ``z2`` enters only (31), ``z4`` only (44),
    ``tau_d`` from (45), and the ESOs are fed the commanded ``T_d``, ``tau_d``
    ((35) and (39) print the commands; (26) prints the actual ``T``, which the
    controller does not measure: the design Condition takes ``T = T_d``). The
    estimates never reach the
    actuators, so the compound disturbance is rejected only through
    ``k_a1 tanh(alpha)``: it falls short of Table I (see tests).
``"repaired"``
    ADRC cancellation: ``+z2`` inside the thrust vector (30) and dropped from
    (31); ``tau_d = J0 B (u_beta/eps1 - z4)`` and ``z4`` dropped from (44); both
    ESOs fed the actuator output predicted by a nominal first-order lag
    (exact ZOH), not the command (fed ``tau_d`` the rotational ESO
    limit-cycles when ``J0 >= J``). As ``delta`` now contains ``z2``,
    ``delta_dot`` gets ``z2_dot = g2 (v~ - z1)``; ``z2_ddot`` in ``delta_ddot``
    is taken as 0 (not observed by a 2nd-order ESO; see the kernel).

Discretisation (control period ``dt``): the ESOs as pole-matched predictors
of the sampled plant (:mod:`controller.laws.eso`), fed the period-mean of their
known input; the auxiliary observers ``alpha``, ``beta`` by one
classical RK4 step per period with ``xi~`` (``sigma~``) extrapolated linearly by
``v~`` (``sigma~_dot``) and every other input held. Estimates used at step k
are those predicted from samples up to k-1 (no algebraic loop).

Every update is one numba kernel call on preallocated arrays.

Limits: if ``sigma~`` switches to its shadow set (an attitude error past 180 deg) the
rotational observers see a jump in ``sigma~`` and go through a transient.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from numba import njit

from controller.math import mrp
from controller.laws.base import Controller, Diagnostics
from controller.params import param
from controller.laws.desired_attitude import dcm_mul, desired_attitude_heading, g_inv_mul, g_mul
from controller.laws.eso import equivalent_gains, eso_discretize, eso_step
from controller.model.vehicle import VehicleModel

__all__ = ["WangSuGains", "WangSu"]


@dataclass(frozen=True)
class WangSuGains:
    """Gains of Section VI; the values the paper leaves open are NOTES.md's."""

    k1: float = param(1.0, "WS_K1", 0.01, 20.0, "1/s", "backstepping gain k1 (29), not given in the paper")
    k2: float = param(3.5, "WS_K2", 0.01, 50.0, "1/s", "backstepping gain k2 (31)")
    k3: float = param(2.0, "WS_K3", 0.01, 50.0, "", "attitude gain k3 (42)")
    k4: float = param(0.2, "WS_K4", 0.01, 50.0, "", "attitude gain k4 (44)")
    k_a1: float = param(1.5, "WS_KA1", 0.01, 20.0, "m/s^2", "bound k_a1 on tanh(alpha) (30)")
    k_a2: float = param(1.5, "WS_KA2", 0.01, 20.0, "m/s^2", "bound k_a2 on tanh(alpha_dot) (30)")
    k_b1: float = param(2.5, "WS_KB1", 0.01, 50.0, "", "bound k_b1 on tanh(beta) (43)")
    k_b2: float = param(2.5, "WS_KB2", 0.01, 50.0, "", "bound k_b2 on tanh(beta_dot) (43)")
    eps1: float = param(0.1, "WS_EPS1", 0.01, 1.0, "", "time-scale factor eps1 (15)")
    w0_xy: float = param(10.0, "WS_W0_XY", 0.5, 200.0, "rad/s", "translational ESO bandwidth, x and y")
    w0_z: float = param(10.0, "WS_W0_Z", 0.5, 200.0, "rad/s", "translational ESO bandwidth, z")
    w1: float = param(40.0, "WS_W1", 0.5, 400.0, "rad/s", "rotational ESO bandwidth")
    thrust_lag: float = param(0.0, "WS_T_LAG", 0.0, 1.0, "s", "nominal thrust lag; 0: the nominal model's")
    torque_lag: float = param(0.0, "WS_TAU_LAG", 0.0, 1.0, "s", "nominal torque lag; 0: the nominal model's")


# ---- layout of the parameter vector P -------------------------------------
_VARIANT, _K1, _K2, _K3, _K4, _KA1, _KA2, _KB1, _KB2, _EPS1 = range(10)
_M0, _G, _J0, _H, _TMAX, _TAUMAX, _AT, _ATAU, _LT, _LTAU = 10, 11, 12, 15, 16, 17, 18, 19, 20, 21
_G1, _G2 = 22, 25  # translational ESO gains g1, g2 per axis (equivalent continuous; g2 gives z2_dot)
_NP = 28
# ---- layout of the observer state S ----------------------------------------
_INIT = 0
_Z1, _Z2, _AL, _ALD = 1, 4, 7, 10
_Z3, _Z4, _BE, _BED = 13, 16, 19, 22
_THAT, _TAUHAT = 25, 26
_NS = 29
# ---- layout of the output vector O -----------------------------------------
_O_T, _O_TAU, _O_Z2, _O_DROT, _O_SD, _O_WD, _O_WDD, _O_SE, _O_TD = 0, 1, 4, 7, 10, 13, 16, 19, 22
_NO = 23

VARIANTS = {"paper": 0.0, "repaired": 1.0}


@njit(cache=True)
def _sech2(x):
    c = math.cosh(x)
    return 1.0 / (c * c)


@njit(cache=True)
def _alpha_acc(a, ad, xt, vt, z2p, k1, k2, ka1, ka2):
    """Auxiliary observer (31): ``z2p`` is ``z2`` (paper) or 0 (repaired)."""
    e1 = xt - a
    e2 = vt - ad + k1 * e1
    return -ka1 * math.tanh(a) - ka2 * math.tanh(ad) + z2p + (k1 + k2) * e2 + (1.0 - k1 * k1) * e1


@njit(cache=True)
def _beta_acc(b, bd, se, sed, z4p, k3, k4, kb1, kb2, eps1):
    """Auxiliary observer (44), ``e4 = eps1 (sigma~_dot - beta_dot) + k3 e3``; ``z4p`` is z4 or 0."""
    e3 = se - b
    e4 = eps1 * (sed - bd) + k3 * e3
    u = -kb1 * math.tanh(b) - kb2 * math.tanh(bd)
    return (u + eps1 * z4p + (k3 + k4) / eps1 * e4 + (1.0 - k3 * k3) / eps1 * e3) / eps1


@njit(cache=True)
def _wang_su_update(x, ref, P, M0, M1, S, O, A):
    """One control period: reads x (16), ref (18); updates S, writes O.

    ``A`` (8,): ``A[0] > 0.5`` flies an attitude setpoint instead of ``ref``:
    ``sigma_d = A[1:4]``, ``omega_d = A[4:7]`` (body), ``T_d = A[7]`` (N) go
    straight into the rotational loop; the translational loop (ESO (26),
    alpha) is frozen meanwhile.
    """
    attitude = A[0] > 0.5
    repaired = P[_VARIANT] > 0.5
    k1 = P[_K1]
    k2 = P[_K2]
    k3 = P[_K3]
    k4 = P[_K4]
    ka1 = P[_KA1]
    ka2 = P[_KA2]
    kb1 = P[_KB1]
    kb2 = P[_KB2]
    eps1 = P[_EPS1]
    m0 = P[_M0]
    g = P[_G]
    h = P[_H]
    sigma = x[6:9]
    omega = x[9:12]
    re3 = mrp.thrust_axis_ned(sigma[0], sigma[1], sigma[2])  # R e3, eq. (6)
    xt = np.empty(3)
    vt = np.empty(3)
    for i in range(3):
        xt[i] = x[i] - ref[i]
        vt[i] = x[3 + i] - ref[3 + i]
    if S[_INIT] == 0.0:  # first update after reset: observers start at rest on the measurement
        S[1:] = 0.0
        for i in range(3):
            S[_Z1 + i] = vt[i]
        S[_THAT] = m0 * g
    z1 = S[_Z1:_Z1 + 3]
    z2 = S[_Z2:_Z2 + 3]
    al = S[_AL:_AL + 3]
    ald = S[_ALD:_ALD + 3]
    T_hat = S[_THAT]

    if attitude:
        T_d = A[7]
        sd = A[1:4].copy()
        wd = A[4:7].copy()
        wdd = np.zeros(3)
    else:
        # ---------------- translational loop, (26), (29)-(31), (34)-(35) --------
        # Thrust the ESO model assumes now: actuator model (repaired) or the last command (paper).
        T_now = T_hat if repaired else O[_O_T] if S[_INIT] != 0.0 else m0 * g
        delta = np.empty(3)
        delta_dot = np.empty(3)
        delta_ddot = np.empty(3)
        for i in range(3):
            ge3 = g if i == 2 else 0.0
            acc = ref[6 + i]
            jerk = ref[9 + i]
            snap = ref[12 + i]
            a = al[i]
            ad = ald[i]
            z2p = 0.0 if repaired else z2[i]
            add = _alpha_acc(a, ad, xt[i], vt[i], z2p, k1, k2, ka1, ka2)
            # ESO model of v~_dot (NOTES on (35)): g e3 - R e3 T/m0 + z2 - xi_d_ddot
            vdot = ge3 - re3[i] * T_now / m0 + z2[i] - acc
            inno = vt[i] - z1[i]
            g2 = P[_G2 + i]
            z2d = g2 * inno  # z2_dot of (26)
            e1d = vt[i] - ad
            e2d = vdot - add + k1 * e1d
            s2a = _sech2(a)
            s2ad = _sech2(ad)
            ta = math.tanh(a)
            tad = math.tanh(ad)
            # (35) corrected: third derivative of alpha; an estimate (v~_dot from the ESO model)
            z2dp = 0.0 if repaired else z2d
            addd = -ka1 * s2a * ad - ka2 * s2ad * add + z2dp + (k1 + k2) * e2d + (1.0 - k1 * k1) * e1d
            zc = z2[i] if repaired else 0.0
            zcd = z2d if repaired else 0.0
            # z2_ddot is taken as 0: a 2nd-order ESO does not observe it, and its innovation
            # form -g1 g2 (v~ - z1) amplifies sampling noise ~g1 g2-fold (omega_d_dot 10x noisier)
            # (30) and (34); d2 tanh/dx2 = -2 tanh sech^2
            delta[i] = m0 * (ge3 - acc + ka1 * ta + ka2 * tad + zc)
            delta_dot[i] = m0 * (-jerk + ka1 * s2a * ad + ka2 * s2ad * add + zcd)
            delta_ddot[i] = m0 * (
                -snap
                + ka1 * (s2a * add - 2.0 * ta * s2a * ad * ad)
                + ka2 * (s2ad * addd - 2.0 * tad * s2ad * add * add)
            )
        T_d, sd, wd, wdd = desired_attitude_heading(delta, delta_dot, delta_ddot, ref[15], ref[16], ref[17])

    # ---------------- rotational loop, (7), (39), (42)-(45) ------------------
    se = mrp.error(sigma, sd)  # C(se) = C(sigma) C(sigma_d)^T = R^T R_d
    we = omega - dcm_mul(se, wd)  # (7) with R~ = C(se) for R = C^T
    sed = g_mul(se, we)  # sigma~_dot = G(se) w~, Lemma 1
    if S[_INIT] == 0.0:
        for i in range(3):
            S[_Z3 + i] = sed[i]
    z3 = S[_Z3:_Z3 + 3]
    z4 = S[_Z4:_Z4 + 3]
    be = S[_BE:_BE + 3]
    bed = S[_BED:_BED + 3]
    v = np.empty(3)
    for i in range(3):
        u = -kb1 * math.tanh(be[i]) - kb2 * math.tanh(bed[i])
        v[i] = u / eps1 - (z4[i] if repaired else 0.0)
    tau = g_inv_mul(se, v)  # B = G(se)^-1
    T_c = min(max(T_d, 0.0), P[_TMAX])
    tau_c = np.empty(3)
    for i in range(3):
        tau_c[i] = min(max(P[_J0 + i] * tau[i], -P[_TAUMAX]), P[_TAUMAX])  # J0 B (.) of (45)

    # ---------------- outputs -----------------------------------------------
    O[_O_T] = T_c
    bz4 = g_inv_mul(se, z4)
    for i in range(3):
        O[_O_TAU + i] = tau_c[i]
        O[_O_Z2 + i] = z2[i]
        O[_O_DROT + i] = bz4[i]
        O[_O_SD + i] = sd[i]
        O[_O_WD + i] = wd[i]
        O[_O_WDD + i] = wdd[i]
        O[_O_SE + i] = se[i]
    O[_O_TD] = T_d

    # ---------------- propagate the observers over [t_k, t_k + h] ----------
    # nominal first-order actuators, exact ZOH: value at t_k+h and mean over the period
    aT = P[_AT]
    aTau = P[_ATAU]
    T_mean = T_c + (T_hat - T_c) * (1.0 - aT) * P[_LT] / h
    S[_THAT] = T_c + (T_hat - T_c) * aT
    tau_eso = np.empty(3)
    for i in range(3):
        th = S[_TAUHAT + i]
        if repaired:
            tau_eso[i] = (tau_c[i] + (th - tau_c[i]) * (1.0 - aTau) * P[_LTAU] / h) / P[_J0 + i]
        else:
            tau_eso[i] = tau_c[i] / P[_J0 + i]
        S[_TAUHAT + i] = tau_c[i] + (th - tau_c[i]) * aTau
    T_eso = T_mean if repaired else T_c
    if not attitude:
        b = np.empty(3)
        for i in range(3):
            # xi_d_ddot averaged over the period (ZOH of b in the ESO): acc + jerk h/2
            b[i] = (g if i == 2 else 0.0) - re3[i] * T_eso / m0 - ref[6 + i] - 0.5 * h * ref[9 + i]
        eso_step(z1, z2, b, vt, M0)  # (26)
    z4_k = z4.copy()  # the estimate used at this step, for the paper's (44)
    brot = g_mul(se, tau_eso)
    eso_step(z3, z4, brot, sed, M1)  # (39), consistent form

    # auxiliary observers: one RK4 step, xi~ / sigma~ extrapolated linearly, the rest held
    hh = 0.5 * h
    for i in range(3):
        if attitude:
            z2p = 0.0
        else:
            z2p = 0.0 if repaired else O[_O_Z2 + i]
        a0 = al[i]
        d0 = ald[i]
        x0 = xt[i]
        v0 = vt[i]
        ka = d0
        kad = _alpha_acc(a0, d0, x0, v0, z2p, k1, k2, ka1, ka2)
        kb = d0 + hh * kad
        kbd = _alpha_acc(a0 + hh * ka, d0 + hh * kad, x0 + hh * v0, v0, z2p, k1, k2, ka1, ka2)
        kc = d0 + hh * kbd
        kcd = _alpha_acc(a0 + hh * kb, d0 + hh * kbd, x0 + hh * v0, v0, z2p, k1, k2, ka1, ka2)
        kd = d0 + h * kcd
        kdd = _alpha_acc(a0 + h * kc, d0 + h * kcd, x0 + h * v0, v0, z2p, k1, k2, ka1, ka2)
        if not attitude:
            al[i] = a0 + h / 6.0 * (ka + 2.0 * kb + 2.0 * kc + kd)
            ald[i] = d0 + h / 6.0 * (kad + 2.0 * kbd + 2.0 * kcd + kdd)

        z4p = 0.0 if repaired else z4_k[i]
        b0 = be[i]
        d0 = bed[i]
        s0 = se[i]
        r0 = sed[i]
        ka = d0
        kad = _beta_acc(b0, d0, s0, r0, z4p, k3, k4, kb1, kb2, eps1)
        kb = d0 + hh * kad
        kbd = _beta_acc(b0 + hh * ka, d0 + hh * kad, s0 + hh * r0, r0, z4p, k3, k4, kb1, kb2, eps1)
        kc = d0 + hh * kbd
        kcd = _beta_acc(b0 + hh * kb, d0 + hh * kbd, s0 + hh * r0, r0, z4p, k3, k4, kb1, kb2, eps1)
        kd = d0 + h * kcd
        kdd = _beta_acc(b0 + h * kc, d0 + h * kcd, s0 + h * r0, r0, z4p, k3, k4, kb1, kb2, eps1)
        be[i] = b0 + h / 6.0 * (ka + 2.0 * kb + 2.0 * kc + kd)
        bed[i] = d0 + h / 6.0 * (kad + 2.0 * kbd + 2.0 * kcd + kdd)
    S[_INIT] = 1.0


def _params(nominal: VehicleModel, gains: WangSuGains, dt: float, variant: float) -> np.ndarray:
    P = np.zeros(_NP)
    P[_VARIANT] = variant
    P[_K1], P[_K2], P[_K3], P[_K4] = gains.k1, gains.k2, gains.k3, gains.k4
    P[_KA1], P[_KA2], P[_KB1], P[_KB2] = gains.k_a1, gains.k_a2, gains.k_b1, gains.k_b2
    P[_EPS1] = gains.eps1
    P[_M0] = nominal.mass
    P[_G] = nominal.gravity
    P[_J0:_J0 + 3] = nominal.inertia_diag
    P[_H] = dt
    P[_TMAX] = nominal.thrust_max
    P[_TAUMAX] = nominal.torque_max
    lt = gains.thrust_lag if gains.thrust_lag > 0.0 else nominal.thrust_lag
    ltau = gains.torque_lag if gains.torque_lag > 0.0 else nominal.torque_lag
    P[_LT], P[_LTAU] = lt, ltau
    P[_AT], P[_ATAU] = math.exp(-dt / lt), math.exp(-dt / ltau)
    geq = equivalent_gains(eso_discretize([gains.w0_xy, gains.w0_xy, gains.w0_z], dt))
    P[_G1:_G1 + 3] = geq[:, 0]
    P[_G2:_G2 + 3] = geq[:, 1]
    return P


class WangSu(Controller):
    """Wang & Su (2015) hierarchical ESO controller, ``variant="repaired"`` or ``"paper"``.

    Parameters
    ----------
    nominal : VehicleModel
        The controller's model: ``m0``, ``J0`` (eq. 9), gravity, actuator lags
        and limits (commands are clipped to ``[0, thrust_max]``, ``+-torque_max``).
    gains : WangSuGains
        Section VI gains plus the values NOTES.md fills in.
    dt : float
        Control period, s; every call to :meth:`update` must be ``dt`` apart.
    variant : {"repaired", "paper"}
        See the module docstring.

    Notes
    -----
    Uses only pos, vel, sigma, omega of ``x``. The reference yaw and its rates
    set the torsion about the thrust axis (a departure from Theorem 1's
    ``sigma_d3 = 0``, which is the heading-0 case).
    ``omega_d_dot`` is an estimate (``v~_dot`` in (35) comes from the ESO
    model); the control law itself does not use it (it is part of the lumped
    ``d2'`` of (37)), it is exposed by :attr:`omega_d_dot_body`.
    """

    name = "wang_su"

    def __init__(
        self,
        nominal: VehicleModel,
        gains: WangSuGains = WangSuGains(),
        dt: float = 0.002,
        variant: str = "repaired",
    ) -> None:
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {sorted(VARIANTS)}, not {variant!r}")
        if not dt > 0.0:
            raise ValueError("dt must be positive")
        self.nominal = nominal
        self.dt = float(dt)
        self.variant = variant
        self._S = np.zeros(_NS)
        self._O = np.zeros(_NO)
        self._NO_ATT = np.zeros(8)  # the kernel's attitude-setpoint argument, off
        self._A = np.zeros(8)
        self.set_gains(gains)
        self.reset(0.0, None)

    # -- Controller interface ------------------------------------------------
    def reset(self, t: float, x: np.ndarray | None) -> None:
        """Observers restart at the first :meth:`update` after this call.

        There ``z1 = v~``, ``z3 = sigma~_dot`` (measured), ``z2 = z4 = 0``,
        ``alpha = beta = 0`` and their rates 0, and the actuator model at
        ``T = m0 g``, ``tau = 0`` (hover, the paper's ``T(0) = m g``). The
        reference is needed for ``v~``, so the work is done in ``update``.
        """
        self._S[:] = 0.0
        self._O[:] = 0.0

    def update(self, t: float, x: np.ndarray, ref: np.ndarray) -> tuple[float, np.ndarray]:
        _wang_su_update(x, ref, self._P, self._M0, self._M1, self._S, self._O, self._NO_ATT)
        O = self._O
        return float(O[_O_T]), O[_O_TAU:_O_TAU + 3].copy()

    def update_attitude(self, t: float, x: np.ndarray, sigma_d, omega_d_body, thrust: float):
        """The rotational loop (39), (42)-(45) on an attitude setpoint (the translational loop frozen)."""
        A = self._A
        A[0] = 1.0
        A[1:4] = sigma_d
        A[4:7] = omega_d_body
        A[7] = thrust
        ref = np.zeros(18)
        ref[0:6] = x[0:6]  # v~ = 0: the translational observers are not run
        _wang_su_update(x, ref, self._P, self._M0, self._M1, self._S, self._O, A)
        O = self._O
        return float(O[_O_T]), O[_O_TAU:_O_TAU + 3].copy()

    def diagnostics(self) -> Diagnostics:
        """``z2`` (m/s^2, NED), ``B z4 = G(sigma~)^-1 z4`` (rad/s^2, body), ``sigma_d``, ``omega_d``.

        ``z4`` itself is in MRP-acceleration units (``sigma~_ddot``); mapped by
        ``B`` it is the compound rotational disturbance as a body angular
        acceleration.
        """
        O = self._O
        return Diagnostics(
            dist_accel_ned=O[_O_Z2:_O_Z2 + 3].copy(),
            dist_rot=O[_O_DROT:_O_DROT + 3].copy(),
            sigma_d=O[_O_SD:_O_SD + 3].copy(),
            omega_d_body=O[_O_WD:_O_WD + 3].copy(),
        )

    @property
    def gains(self) -> WangSuGains:
        return self._gains

    def set_gains(self, gains: WangSuGains) -> None:
        if not isinstance(gains, WangSuGains):
            raise TypeError("gains must be a WangSuGains")
        for f in fields(gains):
            v = float(getattr(gains, f.name))
            if not (math.isfinite(v) and f.metadata["lo"] <= v <= f.metadata["hi"]):
                raise ValueError(f"{f.name} = {v} outside [{f.metadata['lo']}, {f.metadata['hi']}]")
        self._gains = gains
        self._P = _params(self.nominal, gains, self.dt, VARIANTS[self.variant])
        self._M0 = eso_discretize([gains.w0_xy, gains.w0_xy, gains.w0_z], self.dt)
        self._M1 = eso_discretize(gains.w1, self.dt)

    # -- extras --------------------------------------------------------------
    @property
    def omega_d_dot_body(self) -> np.ndarray:
        """Desired angular acceleration of the last update (Theorem 1, chain rule), rad/s^2."""
        return self._O[_O_WDD:_O_WDD + 3].copy()

    @property
    def sigma_err(self) -> np.ndarray:
        """Attitude error ``sigma~`` of the last update, ``C(sigma~) = R^T R_d``."""
        return self._O[_O_SE:_O_SE + 3].copy()

    @property
    def thrust_unclipped(self) -> float:
        """``T_d = |delta|`` of the last update before actuator clipping, N."""
        return float(self._O[_O_TD])
