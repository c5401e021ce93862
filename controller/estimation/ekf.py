"""An error-state extended Kalman filter: IMU propagation, GPS, barometer and magnetometer fusion.

**Nominal state**: position ``p`` (m, NED about home), velocity ``v`` (m/s,
NED), attitude quaternion ``q`` (Hamilton, body FRD to NED; the laws get its
MRP, inside the unit ball), gyro bias ``b_g`` (rad/s), accelerometer bias
``b_a`` (m/s^2) and the barometer's height offset ``b_b`` (m: pressure
altitude minus height above home). **Error state** (16): ``dp, dv, dth, db_g,
db_a, db_b`` with the attitude error in body axes, ``R = R_hat Exp(dth)``.

**Propagation**, at every IMU sample (the nominal state), with
``w = gyro - b_g``, ``f = accel - b_a``::

    p += v dt + (R f + g e3) dt^2 / 2,   v += (R f + g e3) dt,   q = q (x) Exp(w dt)

and once per control period (the covariance, first order over the period's
``Dt`` with its mean ``w``, ``f`` and the attitude at its end)::

    P = F P F^T + Q,   F = I + A Dt,
    A: dp' = dv,  dv' = -R [f x] dth - R db_a,  dth' = -[w x] dth - db_g  (biases: random walks)
    Q = Dt diag(0, s_a^2, s_g^2, s_bg^2, s_ba^2, s_bb^2)

``s_g``, ``s_a`` the gyro and accelerometer noise densities, ``s_bg``,
``s_ba``, ``s_bb`` the bias random walks. **Updates**, sequential scalar
updates with an innovation gate (``innovation^2 > gate^2 S`` rejects the
sample and counts it, PX4 EKF2's default gates), the error injected into
the nominal state after each sensor:

- GPS (a 3D fix only): position and velocity at the sample's time of
  validity, predicted from the history of the nominal state (one entry per
  control period, kept corrected by every later update) so the receiver's
  latency does not bias the estimate; the correction is applied now.
- Barometer: pressure altitude of the standard atmosphere
  (:func:`controller.model.atmosphere.pressure_altitude`) ``= -p_z + b_b``,
  the noise turned from Pa into m with the density there; ``b_b`` set from
  the first sample.
- Magnetometer: ``m = R^T m_earth``, three axes, ``m_earth`` the dipole field
  at home (:func:`controller.model.geomagnetic.dipole_field_ned`).

**Start**: :meth:`Ekf.reset` takes the state handed to it (the aligned start
a controller process has from its first message: position, velocity and
attitude as given, biases zero) with small initial uncertainties, then the
filter runs on the sensors only; the message's true state is never read
again. **Bad input**: a sample with a non-finite value (or an IMU time that
does not advance) is dropped and counted, never propagated; a numerical
failure restores the state before the update and is counted.

The defaults of :class:`EkfConfig` are the simulated sensors' parameters
(``sitl.sensors``): a filter told the true noise is the one whose NEES
can be checked. Every update is one numba kernel call on preallocated arrays.

Over 500 lines: one filter, its numba kernels (predict, the four fusions, the delayed-state buffer)
share the state and covariance layout defined here; apart they would each restate it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from controller.model import atmosphere
from controller.model import measurements as M
from controller.model.geomagnetic import dipole_field_ned
from controller.model.home import DEFAULT_HOME
from controller.params import check_fields

__all__ = ["EkfConfig", "Ekf", "N_ERR", "STAT_NAMES"]

N_ERR = 16
_EP, _EV, _ETH, _EBG, _EBA, _EBB = 0, 3, 6, 9, 12, 15


@dataclass(frozen=True)
class EkfConfig:
    gyro_noise: float = 1.8665e-4  # rad/s/sqrt(Hz), gyro white noise density (the simulated IMU's)
    accel_noise: float = 1.86e-3  # m/s^2/sqrt(Hz), accelerometer white noise density
    gyro_bias_noise: float = 3.8785e-5  # rad/s^2/sqrt(Hz), random walk of the gyro bias
    accel_bias_noise: float = 6.0e-3  # m/s^3/sqrt(Hz), random walk of the accelerometer bias
    gyro_bias_init: float = 0.0087  # rad/s, 1-sigma of the gyro bias at start (the IMU's turn-on bias)
    accel_bias_init: float = 0.196  # m/s^2, 1-sigma of the accelerometer bias at start
    gps_pos_noise_h: float = 0.2  # m, 1-sigma of a GPS position, north and east
    gps_pos_noise_v: float = 0.5  # m, down
    gps_vel_noise: tuple[float, float, float] = (0.06, 0.077, 0.158)  # m/s, 1-sigma N, E, D
    baro_noise: float = 1.0  # Pa, 1-sigma of a pressure sample
    baro_bias_noise: float = 1.0e-3  # m/sqrt(s), random walk of the barometer's height offset
    mag_noise: tuple[float, float, float] = (0.02, 0.02, 0.03)  # gauss, 1-sigma per axis
    home_lat: float = DEFAULT_HOME[0]  # deg, where the earth field is predicted (the dipole's)
    home_lon: float = DEFAULT_HOME[1]  # deg
    gravity: float = 9.81  # m/s^2, along +z NED (the plant's)
    init_pos_sigma: float = 0.01  # m, 1-sigma at the aligned start
    init_vel_sigma: float = 0.01  # m/s
    init_att_sigma: float = 0.002  # rad
    init_baro_sigma: float = 0.1  # m, of the barometer offset set from its first sample
    gps_gate: float = 5.0  # innovation gate, standard deviations; PX4 EKF2_GPS_P_GATE, EKF2_GPS_V_GATE
    baro_gate: float = 5.0  # PX4 EKF2_BARO_GATE
    mag_gate: float = 3.0  # PX4 EKF2_MAG_GATE

    def __post_init__(self) -> None:
        check_fields(self, signed=("home_lat", "home_lon"),
                     positive=("gyro_noise", "accel_noise", "gps_pos_noise_h", "gps_pos_noise_v", "gps_vel_noise",
                               "baro_noise", "mag_noise", "gravity", "gps_gate", "baro_gate", "mag_gate",
                               "init_pos_sigma", "init_vel_sigma", "init_att_sigma", "init_baro_sigma"))


# ---- the packed configuration ---------------------------------------------------------------
_C_G2, _C_A2, _C_BG2, _C_BA2, _C_BB2 = 0, 1, 2, 3, 4
_C_GPH, _C_GPV, _C_GV = 5, 6, 7  # GPS variances (_C_GV: 3)
_C_BARO = 10  # Pa^2
_C_MAG = 11  # 3 variances
_C_FIELD = 14  # 3, gauss NED
_C_GRAV = 17
_C_GATE_GPS, _C_GATE_BARO, _C_GATE_MAG = 18, 19, 20
_C_P0 = 21  # 16 initial variances (the barometer's is used when its offset is set)
_NC = _C_P0 + N_ERR

# ---- the working array: nominal state, bookkeeping, statistics, covariance, history -----------
_W_P, _W_V, _W_Q, _W_BG, _W_BA, _W_BB = 0, 3, 6, 10, 13, 16
_W_T = 17  # time of the last IMU sample used
_W_HELD = 18  # the last good IMU sample (gyro 3, accel 3), for a dropped one
_W_FLAGS = 24  # bit 0: barometer offset set
_W_CP, _W_CV = 25, 28  # corrections applied since the start (position, velocity), for the history
_W_HEAD, _W_HN = 31, 32
_W_OMEGA = 33  # (3) this period's mean corrected rate
_W_TGPS = 36  # time of validity of the last GPS sample fused
_W_STATS = 40
STAT_NAMES = (
    "imu_dropped", "gps_dropped", "baro_dropped", "mag_dropped",  # non-finite or out-of-order samples
    "gps_rejected", "baro_rejected", "mag_rejected",  # innovation gate
    "gps_fused", "baro_fused", "mag_fused", "numeric_restores",
    "vel_test_ratio", "pos_horiz_test_ratio", "pos_vert_test_ratio", "hgt_test_ratio", "mag_test_ratio",
    "t_gps", "t_baro", "t_mag",  # s, simulated time of the last fusion of each
    "gps_last_rejected",  # 1: the last GPS sample with a fix failed the gate
)
(_S_IMU_D, _S_GPS_D, _S_BARO_D, _S_MAG_D, _S_GPS_R, _S_BARO_R, _S_MAG_R, _S_GPS_F, _S_BARO_F, _S_MAG_F,
 _S_NUM, _S_VEL_TR, _S_POSH_TR, _S_POSV_TR, _S_HGT_TR, _S_MAG_TR, _S_T_GPS, _S_T_BARO, _S_T_MAG,
 _S_GPS_LAST_R) = range(20)
_W_P_COV = _W_STATS + 24
_HIST = 256  # control periods of history (0.5 s at 500 Hz)
_HSTRIDE = 7  # t, p - corrections (3), v - corrections (3)
_W_HIST = _W_P_COV + N_ERR * N_ERR
_NW = _W_HIST + _HIST * _HSTRIDE
_W_BACKUP = _NW  # a copy of [0, _W_HIST) taken before each update
_NW_ALL = _NW + _W_HIST


# ---- quaternion helpers (Hamilton, [w, x, y, z], body to NED) -----------------------------------
@njit(cache=True)
def _quat_dcm(w, o):
    """``R`` (body to NED) of the quaternion at ``w[o:o+4]``."""
    R = np.empty((3, 3))
    _quat_dcm_into(w, o, R)
    return R


@njit(cache=True)
def _quat_dcm_into(w, o, R):
    """``R`` (body to NED) of the quaternion at ``w[o:o+4]`` into ``R`` (3x3), without allocating."""
    a, b, c, d = w[o], w[o + 1], w[o + 2], w[o + 3]
    R[0, 0] = a * a + b * b - c * c - d * d
    R[0, 1] = 2.0 * (b * c - a * d)
    R[0, 2] = 2.0 * (b * d + a * c)
    R[1, 0] = 2.0 * (b * c + a * d)
    R[1, 1] = a * a - b * b + c * c - d * d
    R[1, 2] = 2.0 * (c * d - a * b)
    R[2, 0] = 2.0 * (b * d - a * c)
    R[2, 1] = 2.0 * (c * d + a * b)
    R[2, 2] = a * a - b * b - c * c + d * d


@njit(cache=True)
def _quat_rotate_inplace(w, o, r0, r1, r2):
    """``q = q (x) Exp(r)`` (a body-axes rotation vector ``r``, rad), normalised."""
    ang = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    if ang < 1e-12:
        c, s = 1.0, 0.5
    else:
        c, s = math.cos(0.5 * ang), math.sin(0.5 * ang) / ang
    d0, d1, d2, d3 = c, s * r0, s * r1, s * r2
    a, b, cc, d = w[o], w[o + 1], w[o + 2], w[o + 3]
    q0 = a * d0 - b * d1 - cc * d2 - d * d3
    q1 = a * d1 + b * d0 + cc * d3 - d * d2
    q2 = a * d2 - b * d3 + cc * d0 + d * d1
    q3 = a * d3 + b * d2 - cc * d1 + d * d0
    n = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    w[o], w[o + 1], w[o + 2], w[o + 3] = q0 / n, q1 / n, q2 / n, q3 / n


@njit(cache=True)
def _finite(a, lo, hi):
    for i in range(lo, hi):
        if not math.isfinite(a[i]):
            return False
    return True


# ---- reset -----------------------------------------------------------------------------------
@njit(cache=True)
def _reset(w, c, t, x):
    w[:] = 0.0
    for i in range(3):
        w[_W_P + i] = x[i]
        w[_W_V + i] = x[3 + i]
    s0, s1, s2 = x[6], x[7], x[8]
    ss = s0 * s0 + s1 * s1 + s2 * s2
    w[_W_Q] = (1.0 - ss) / (1.0 + ss)
    w[_W_Q + 1] = 2.0 * s0 / (1.0 + ss)
    w[_W_Q + 2] = 2.0 * s1 / (1.0 + ss)
    w[_W_Q + 3] = 2.0 * s2 / (1.0 + ss)
    w[_W_T] = t
    w[_W_TGPS] = -1e300
    for i in (_S_T_GPS, _S_T_BARO, _S_T_MAG):
        w[_W_STATS + i] = -1e9  # never fused
    for i in range(3):
        w[_W_OMEGA + i] = x[9 + i]
    w[_W_HELD + 5] = -c[_C_GRAV]
    P = w[_W_P_COV:_W_P_COV + N_ERR * N_ERR].reshape((N_ERR, N_ERR))
    for i in range(N_ERR):
        P[i, i] = c[_C_P0 + i]


# ---- covariance prediction ----------------------------------------------------------------------
@njit(cache=True)
def _predict_cov(P, R, f0, f1, f2, w0, w1, w2, dt, c):
    """``P = F P F^T + Q`` with ``F = I + A dt`` (module docstring), exploiting the sparsity of ``A``."""
    n = N_ERR
    # M1 = -R [f x], M2 = -R, W = -[w x]
    M1 = np.empty((3, 3))
    for i in range(3):
        M1[i, 0] = -(R[i, 1] * f2 - R[i, 2] * f1)
        M1[i, 1] = -(R[i, 2] * f0 - R[i, 0] * f2)
        M1[i, 2] = -(R[i, 0] * f1 - R[i, 1] * f0)
    W = np.zeros((3, 3))
    W[0, 1], W[0, 2], W[1, 0], W[1, 2], W[2, 0], W[2, 1] = w2, -w1, -w2, w0, w1, -w0
    X = np.zeros((n, n))  # A P
    for j in range(n):
        for i in range(3):
            X[i, j] = P[3 + i, j]
            X[3 + i, j] = (M1[i, 0] * P[6, j] + M1[i, 1] * P[7, j] + M1[i, 2] * P[8, j]
                           - R[i, 0] * P[12, j] - R[i, 1] * P[13, j] - R[i, 2] * P[14, j])
            X[6 + i, j] = W[i, 0] * P[6, j] + W[i, 1] * P[7, j] + W[i, 2] * P[8, j] - P[9 + i, j]
    Y = np.zeros((n, n))  # A P A^T = X A^T
    for i in range(n):
        for j in range(3):
            Y[i, j] = X[i, 3 + j]
            Y[i, 3 + j] = (M1[j, 0] * X[i, 6] + M1[j, 1] * X[i, 7] + M1[j, 2] * X[i, 8]
                           - R[j, 0] * X[i, 12] - R[j, 1] * X[i, 13] - R[j, 2] * X[i, 14])
            Y[i, 6 + j] = W[j, 0] * X[i, 6] + W[j, 1] * X[i, 7] + W[j, 2] * X[i, 8] - X[i, 9 + j]
    dt2 = dt * dt
    for i in range(n):
        for j in range(i, n):
            v = P[i, j] + dt * (X[i, j] + X[j, i]) + dt2 * Y[i, j]
            P[i, j] = v
            P[j, i] = v
    for i in range(3):
        P[3 + i, 3 + i] += c[_C_A2] * dt
        P[6 + i, 6 + i] += c[_C_G2] * dt
        P[9 + i, 9 + i] += c[_C_BG2] * dt
        P[12 + i, 12 + i] += c[_C_BA2] * dt
    P[15, 15] += c[_C_BB2] * dt


# ---- scalar update --------------------------------------------------------------------------------
@njit(cache=True)
def _fuse(P, dx, h, z_minus_h, r, gate):
    """One scalar update ``z = h(x) + H dx``; returns the test ratio (> 1: rejected, nothing changed)."""
    n = N_ERR
    ph = np.zeros(n)
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += P[i, j] * h[j]
        ph[i] = acc
    s = r
    hdx = 0.0
    for i in range(n):
        s += h[i] * ph[i]
        hdx += h[i] * dx[i]
    y = z_minus_h - hdx
    ratio = y * y / (gate * gate * s)
    if not (s > 0.0) or not ratio <= 1.0:
        return ratio if math.isfinite(ratio) else 1e30
    for i in range(n):
        k = ph[i] / s
        dx[i] += k * y
        for j in range(n):
            P[i, j] -= k * ph[j]
    return ratio


@njit(cache=True)
def _inject(w, dx):
    """Move the error estimate into the nominal state (and the history's corrections); zero it."""
    for i in range(3):
        w[_W_P + i] += dx[_EP + i]
        w[_W_V + i] += dx[_EV + i]
        w[_W_CP + i] += dx[_EP + i]
        w[_W_CV + i] += dx[_EV + i]
        w[_W_BG + i] += dx[_EBG + i]
        w[_W_BA + i] += dx[_EBA + i]
    w[_W_BB] += dx[_EBB]
    _quat_rotate_inplace(w, _W_Q, dx[_ETH], dx[_ETH + 1], dx[_ETH + 2])
    dx[:] = 0.0


@njit(cache=True)
def _account(w, dx, st, rejected, i_rejected, i_fused, i_time, t):
    """Count a sensor's sample as rejected or fused (with its time), then inject what was fused."""
    if rejected:
        st[i_rejected] += 1.0
    else:
        st[i_fused] += 1.0
        st[i_time] = t
    _inject(w, dx)


@njit(cache=True)
def _history_at(w, t):
    """Nominal position and velocity at time ``t`` (the nearest history entry, kept corrected)."""
    hist = w[_W_HIST:_W_HIST + _HIST * _HSTRIDE]
    n = int(w[_W_HN])
    head = int(w[_W_HEAD])  # the next slot to write: the newest is head - 1
    best = -1
    best_d = 1e300
    for j in range(n):
        slot = (head - 1 - j) % _HIST
        d = abs(hist[slot * _HSTRIDE] - t)
        if d < best_d:
            best_d = d
            best = slot
        elif d > best_d:
            break  # times fall monotonically going back
    out = np.empty(6)
    if best < 0:
        for i in range(3):
            out[i] = w[_W_P + i]
            out[3 + i] = w[_W_V + i]
        return out
    o = best * _HSTRIDE
    for i in range(3):
        out[i] = hist[o + 1 + i] + w[_W_CP + i]
        out[3 + i] = hist[o + 4 + i] + w[_W_CV + i]
    return out


# ---- one control period ------------------------------------------------------------------------------
@njit(cache=True)
def _update(w, c, meas, out):
    """Propagate over the period's IMU samples, fuse what arrived, write the estimate (16) into ``out``."""
    w[_W_BACKUP:_W_BACKUP + _W_HIST] = w[0:_W_HIST]
    st = w[_W_STATS:_W_STATS + 24]
    P = w[_W_P_COV:_W_P_COV + N_ERR * N_ERR].reshape((N_ERR, N_ERR))
    g = c[_C_GRAV]
    n = int(meas[M.M_N_IMU])
    flags = int(meas[M.M_FLAGS])
    t_total = 0.0
    sw0 = sw1 = sw2 = sf0 = sf1 = sf2 = 0.0
    used = 0
    R = np.empty((3, 3))
    for i in range(n):
        o = M.M_IMU + i * M.IMU_STRIDE
        ti = meas[o]
        dt = ti - w[_W_T]
        if not (math.isfinite(ti) and dt > 0.0 and dt < 1.0):
            st[_S_IMU_D] += 1.0
            continue
        if _finite(meas, o + 1, o + 7):
            for j in range(6):
                w[_W_HELD + j] = meas[o + 1 + j]
        else:
            st[_S_IMU_D] += 1.0  # the interval is flown on the last good sample
        w0 = w[_W_HELD] - w[_W_BG]
        w1 = w[_W_HELD + 1] - w[_W_BG + 1]
        w2 = w[_W_HELD + 2] - w[_W_BG + 2]
        f0 = w[_W_HELD + 3] - w[_W_BA]
        f1 = w[_W_HELD + 4] - w[_W_BA + 1]
        f2 = w[_W_HELD + 5] - w[_W_BA + 2]
        _quat_dcm_into(w, _W_Q, R)
        for j in range(3):
            a = R[j, 0] * f0 + R[j, 1] * f1 + R[j, 2] * f2 + (g if j == 2 else 0.0)
            w[_W_P + j] += w[_W_V + j] * dt + 0.5 * a * dt * dt
            w[_W_V + j] += a * dt
        _quat_rotate_inplace(w, _W_Q, w0 * dt, w1 * dt, w2 * dt)
        w[_W_T] = ti
        t_total += dt
        sw0 += w0 * dt
        sw1 += w1 * dt
        sw2 += w2 * dt
        sf0 += f0 * dt
        sf1 += f1 * dt
        sf2 += f2 * dt
        used += 1
    _quat_dcm_into(w, _W_Q, R)
    if used > 0:
        inv = 1.0 / t_total
        _predict_cov(P, R, sf0 * inv, sf1 * inv, sf2 * inv, sw0 * inv, sw1 * inv, sw2 * inv, t_total, c)
        w[_W_OMEGA] = sw0 * inv
        w[_W_OMEGA + 1] = sw1 * inv
        w[_W_OMEGA + 2] = sw2 * inv
        # history: one entry per period, stored without the corrections made so far
        head = int(w[_W_HEAD])
        o = _W_HIST + head * _HSTRIDE
        w[o] = w[_W_T]
        for j in range(3):
            w[o + 1 + j] = w[_W_P + j] - w[_W_CP + j]
            w[o + 4 + j] = w[_W_V + j] - w[_W_CV + j]
        w[_W_HEAD] = (head + 1) % _HIST
        w[_W_HN] = min(w[_W_HN] + 1.0, float(_HIST))
    dx = np.zeros(N_ERR)
    h = np.zeros(N_ERR)
    # barometer
    if flags & M.NEW_BARO and flags & M.PRESENT_BARO:
        o = M.M_BARO
        pa = meas[o + M.B_PRESSURE]
        if not (_finite(meas, o, o + 3) and pa > 0.0):
            st[_S_BARO_D] += 1.0
        else:
            hb = atmosphere.pressure_altitude(pa)
            rho = pa / (atmosphere.R_AIR * atmosphere.temperature(hb))
            sd_m = math.sqrt(c[_C_BARO]) / (rho * atmosphere.G0)
            if int(w[_W_FLAGS]) & 1 == 0:
                w[_W_BB] = hb + w[_W_P + 2]
                P[15, 15] = c[_C_P0 + 15]
                w[_W_FLAGS] = float(int(w[_W_FLAGS]) | 1)
            else:
                h[:] = 0.0
                h[_EP + 2] = -1.0
                h[_EBB] = 1.0
                ratio = _fuse(P, dx, h, hb - (-w[_W_P + 2] + w[_W_BB]), sd_m * sd_m, c[_C_GATE_BARO])
                st[_S_HGT_TR] = ratio
                _account(w, dx, st, ratio > 1.0, _S_BARO_R, _S_BARO_F, _S_T_BARO, meas[o])
    # magnetometer
    if flags & M.NEW_MAG and flags & M.PRESENT_MAG:
        o = M.M_MAG
        if not _finite(meas, o, o + 4):
            st[_S_MAG_D] += 1.0
        else:
            _quat_dcm_into(w, _W_Q, R)
            e0, e1, e2 = c[_C_FIELD], c[_C_FIELD + 1], c[_C_FIELD + 2]
            m0 = R[0, 0] * e0 + R[1, 0] * e1 + R[2, 0] * e2  # R^T m_earth
            m1 = R[0, 1] * e0 + R[1, 1] * e1 + R[2, 1] * e2
            m2 = R[0, 2] * e0 + R[1, 2] * e1 + R[2, 2] * e2
            mb = (m0, m1, m2)
            # d(R^T m)/d(dth) = [R^T m x]
            rows = ((0.0, -m2, m1), (m2, 0.0, -m0), (-m1, m0, 0.0))
            worst = 0.0
            rejected = False
            for i in range(3):
                h[:] = 0.0
                h[_ETH], h[_ETH + 1], h[_ETH + 2] = rows[i][0], rows[i][1], rows[i][2]
                ratio = _fuse(P, dx, h, meas[o + 1 + i] - mb[i], c[_C_MAG + i], c[_C_GATE_MAG])
                worst = max(worst, ratio)
                rejected = rejected or ratio > 1.0
            st[_S_MAG_TR] = worst
            _account(w, dx, st, rejected, _S_MAG_R, _S_MAG_F, _S_T_MAG, meas[o])
    # GPS
    if flags & M.NEW_GPS and flags & M.PRESENT_GPS:
        o = M.M_GPS
        if not _finite(meas, o, o + M.GPS_SIZE):
            st[_S_GPS_D] += 1.0
        elif meas[o + M.G_FIX] >= M.GPS_FIX_3D and meas[o] > w[_W_TGPS]:
            past = _history_at(w, meas[o])
            ratios = np.zeros(6)
            for i in range(6):
                h[:] = 0.0
                h[i] = 1.0
                if i < 3:
                    r = c[_C_GPV] if i == 2 else c[_C_GPH]
                else:
                    r = c[_C_GV + i - 3]
                ratios[i] = _fuse(P, dx, h, meas[o + 1 + i] - past[i], r, c[_C_GATE_GPS])
            st[_S_POSH_TR] = max(ratios[0], ratios[1])
            st[_S_POSV_TR] = ratios[2]
            st[_S_VEL_TR] = max(ratios[3], max(ratios[4], ratios[5]))
            st[_S_GPS_LAST_R] = 1.0 if ratios.max() > 1.0 else 0.0
            w[_W_TGPS] = meas[o]
            _account(w, dx, st, ratios.max() > 1.0, _S_GPS_R, _S_GPS_F, _S_T_GPS, meas[o])
    # a numerical failure: back to the state before this update
    ok = _finite(w, 0, _W_STATS)
    for i in range(N_ERR):
        ok = ok and P[i, i] > 0.0 and math.isfinite(P[i, i])
    if not ok:
        stats = st.copy()
        w[0:_W_HIST] = w[_W_BACKUP:_W_BACKUP + _W_HIST]
        w[_W_STATS:_W_STATS + 24] = stats
        st[_S_NUM] += 1.0
    # the estimate in the plant-state layout
    for i in range(3):
        out[i] = w[_W_P + i]
        out[3 + i] = w[_W_V + i]
        out[9 + i] = w[_W_OMEGA + i]
    q0, q1, q2, q3 = w[_W_Q], w[_W_Q + 1], w[_W_Q + 2], w[_W_Q + 3]
    if q0 < 0.0:
        q0, q1, q2, q3 = -q0, -q1, -q2, -q3
    out[6] = q1 / (1.0 + q0)
    out[7] = q2 / (1.0 + q0)
    out[8] = q3 / (1.0 + q0)
    for i in range(12, 16):
        out[i] = 0.0
    return used


def _pack(cfg: EkfConfig) -> np.ndarray:
    c = np.zeros(_NC)
    c[_C_G2] = cfg.gyro_noise ** 2
    c[_C_A2] = cfg.accel_noise ** 2
    c[_C_BG2] = cfg.gyro_bias_noise ** 2
    c[_C_BA2] = cfg.accel_bias_noise ** 2
    c[_C_BB2] = cfg.baro_bias_noise ** 2
    c[_C_GPH] = cfg.gps_pos_noise_h ** 2
    c[_C_GPV] = cfg.gps_pos_noise_v ** 2
    c[_C_GV:_C_GV + 3] = np.square(cfg.gps_vel_noise)
    c[_C_BARO] = cfg.baro_noise ** 2
    c[_C_MAG:_C_MAG + 3] = np.square(cfg.mag_noise)
    c[_C_FIELD:_C_FIELD + 3] = dipole_field_ned(cfg.home_lat, cfg.home_lon)
    c[_C_GRAV] = cfg.gravity
    c[_C_GATE_GPS], c[_C_GATE_BARO], c[_C_GATE_MAG] = cfg.gps_gate, cfg.baro_gate, cfg.mag_gate
    p0 = np.concatenate([np.full(3, cfg.init_pos_sigma), np.full(3, cfg.init_vel_sigma),
                         np.full(3, cfg.init_att_sigma), np.full(3, cfg.gyro_bias_init),
                         np.full(3, cfg.accel_bias_init), [cfg.init_baro_sigma]])
    c[_C_P0:_C_P0 + N_ERR] = p0 ** 2
    return c


def _part(start: int, n: int, doc: str) -> property:
    """A read-only property: a copy of ``n`` entries of the working array from ``start``."""
    return property(lambda self: self._w[start:start + n].copy(), doc=doc)


class Ekf:
    """The error-state EKF as an :class:`~controller.estimation.base.Estimator` (module docstring)."""

    name = "ekf"
    needs_measurements = True

    def __init__(self, config: EkfConfig = EkfConfig()) -> None:
        self.config = config
        self._c = _pack(config)
        self._w = np.zeros(_NW_ALL)
        self._out = np.zeros(16)
        self.t = math.nan

    def reset(self, t: float, x: np.ndarray) -> None:
        """Start from the state ``x`` at ``t`` (the aligned start), biases zero (module docstring)."""
        x = np.ascontiguousarray(x, dtype=np.float64)
        if x.shape != (16,) or not np.all(np.isfinite(x[:12])) or not math.isfinite(t):
            raise ValueError("the EKF starts from a finite state (16,) at a finite time")
        _reset(self._w, self._c, float(t), x)
        self._out[:] = x
        self._out[12:] = 0.0
        self.t = float(t)

    def update(self, t: float, x: np.ndarray, meas: np.ndarray | None = None) -> np.ndarray:
        """The estimate (16, the plant-state layout; thrust and torque 0: not estimated) after the period's samples.

        ``x`` (the message's true state) is not read. The returned array is
        reused by the next call: copy what you keep.
        """
        if meas is None:
            raise ValueError("the EKF runs on sensor samples: the state came without any "
                             "(start the simulator with --sensors)")
        _update(self._w, self._c, meas, self._out)
        self.t = float(t)
        return self._out

    # ---- what it believes ------------------------------------------------------------------------
    @property
    def estimate(self) -> np.ndarray:
        return self._out.copy()

    @property
    def covariance(self) -> np.ndarray:
        """The error-state covariance (16, 16): dp, dv, dth (body), db_g, db_a, db_b."""
        return self._w[_W_P_COV:_W_P_COV + N_ERR * N_ERR].reshape(N_ERR, N_ERR).copy()

    quaternion = _part(_W_Q, 4, "The attitude, Hamilton ``[w, x, y, z]``, body FRD to NED.")
    gyro_bias = _part(_W_BG, 3, "The gyro bias, rad/s.")
    accel_bias = _part(_W_BA, 3, "The accelerometer bias, m/s^2.")

    @property
    def baro_offset(self) -> float:
        return float(self._w[_W_BB])

    @property
    def stats(self) -> dict[str, float]:
        """Counters (dropped, rejected, fused samples), the latest innovation test ratios, last fusion times."""
        s = self._w[_W_STATS:_W_STATS + len(STAT_NAMES)]
        return {name: float(v) for name, v in zip(STAT_NAMES, s)}

    def summary(self) -> dict:
        """What a ground station is told (``controller.transport.wire.EstimatorStatusMsg`` fields):
        the estimate, its 1-sigma, the biases, the latest test ratios, how long since each sensor was
        fused (s) and the counters."""
        s = self.stats
        sd = np.sqrt(np.maximum(np.diag(self.covariance), 0.0))
        t = self.t if math.isfinite(self.t) else 0.0
        return {
            "t": t, "x": self._out[0:12].copy(), "pos_sd": sd[0:3], "vel_sd": sd[3:6], "att_sd": sd[6:9],
            "gyro_bias": self.gyro_bias, "accel_bias": self.accel_bias, "baro_offset": self.baro_offset,
            "vel_ratio": s["vel_test_ratio"], "pos_horiz_ratio": s["pos_horiz_test_ratio"],
            "pos_vert_ratio": s["pos_vert_test_ratio"], "hgt_ratio": s["hgt_test_ratio"],
            "mag_ratio": s["mag_test_ratio"],
            "since_gps": min(t - s["t_gps"], 1e9), "since_baro": min(t - s["t_baro"], 1e9),
            "since_mag": min(t - s["t_mag"], 1e9), "gps_glitch": bool(s["gps_last_rejected"]),
            "dropped": int(s["imu_dropped"] + s["gps_dropped"] + s["baro_dropped"] + s["mag_dropped"]),
            "gps_rejected": int(s["gps_rejected"]), "baro_rejected": int(s["baro_rejected"]),
            "mag_rejected": int(s["mag_rejected"]),
        }

    def error_state(self, x_true: np.ndarray) -> np.ndarray:
        """``[p - p_hat, v - v_hat, Log(R_hat^T R)]`` (9): the truth minus the estimate, the EKF's error convention."""
        from controller.math import mrp

        x_true = np.ascontiguousarray(x_true, dtype=np.float64)
        R = mrp.body_to_earth(x_true[6:9])
        Rh = _quat_dcm(self._w, _W_Q)
        E = Rh.T @ R
        ang = math.acos(min(1.0, max(-1.0, 0.5 * (np.trace(E) - 1.0))))
        v = np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
        th = v * (0.5 * ang / math.sin(ang)) if ang > 1e-9 else 0.5 * v
        return np.concatenate([x_true[0:3] - self._w[_W_P:_W_P + 3], x_true[3:6] - self._w[_W_V:_W_V + 3], th])

    def nees(self, x_true: np.ndarray) -> float:
        """Normalised estimation error squared of position, velocity and attitude (9 degrees of freedom)."""
        e = self.error_state(x_true)
        P = self.covariance[0:9, 0:9]
        return float(e @ np.linalg.solve(P, e))
