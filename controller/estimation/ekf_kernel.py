"""The EKF's numba kernels and the layout of their arrays (the model is :mod:`controller.estimation.ekf`'s).

Split from :mod:`controller.estimation.ekf` so that each module stays one
concept: this one is the per-period arithmetic (propagation, the aid sources
and PX4 EKF2's checks, resets and constraints), that one the configuration,
the :class:`~controller.estimation.ekf.Ekf` class and what it reports.

Over 500 lines: the kernels share one flat layout of the control block and
call each other inside one compiled update, so a split would only spread one
layout over several files.

One call of :func:`update` per control period, on preallocated arrays. The
PX4 EKF2 logic it follows (PX4 v1.15, ``src/modules/ekf2/EKF/``), each
part on simulated time:

- **Aid sources** as EKF2's: GNSS velocity (3 axes, one test: any axis over
  its gate rejects the sample, ``gps_control.cpp``), GNSS horizontal position
  (2 axes, one test), GNSS height, barometer height, magnetometer. A test
  ratio is ``innovation^2 / (gate^2 S)`` (``ekf_helper.cpp``
  ``updateAidSourceStatus``); what is reported is its square root, as
  ``estimator_status`` has it.
- **GNSS checks** (``gps_checks.cpp``): a sample is good with a 3D fix,
  ``eph <= EKF2_REQ_EPH``, ``epv <= EKF2_REQ_EPV`` and at least
  ``EKF2_REQ_NSATS`` satellites. GNSS fusion starts after 5 s of good samples
  (with a reset when the first test fails), and stops when no good sample has
  come for ``reset_timeout_max`` (7 s: "GNSS quality poor" / "GNSS data
  stopped"). The filter starts with GNSS fusion on (the aligned start).
- **Fusion timeouts** (``gps_control.cpp``): GNSS velocity or position
  rejected for ``reset_timeout_max`` (7 s) while the checks pass: the state is
  reset to the GNSS sample (``resetVelocityToGnss``,
  ``resetHorizontalPositionToGnss``: value and variance, correlations
  zeroed). Height (``height_control.cpp``, ``baro_height_control.cpp``,
  ``gnss_height_control.cpp``): a height source failing for
  ``hgt_fusion_timeout_max`` (5 s) while another works is stopped (the
  barometer is then faulted for the flight, as EKF2's ``baro_fault``); when
  every height source fails for 5 s, or the vertical accelerometer has been
  bad for ``bad_acc_reset_delay_us`` (0.5 s), the height is reset to the
  reference (GNSS, ``EKF2_HGT_REF`` 1; the barometer when GNSS height is
  stopped) and, with no vertical velocity aiding, the vertical velocity to 0.
- **Bad vertical accelerometer** (``height_control.cpp``
  ``checkVerticalAccelerationHealth``, ``estimateInertialNavFallingLikelihood``):
  the signed normalised innovations of the height sources and the GNSS
  vertical velocity against ``vert_innov_test_lim`` (3) and
  ``vert_innov_test_min`` (1), clipping counted over 1 s (departure: the
  innovations are EKF2's filtered ones, 0.5 s: told the sensors' true noise,
  this filter's raw innovations pass 3 sigma once in 370 samples, which EKF2's
  tuned-wide noise makes rare); declared, it holds
  ``BADACC_PROBATION`` (3 s), the accelerometer process noise is
  ``BADACC_BIAS_PNOISE`` (4.9 m/s^2, ``covariance.cpp``; also for a period
  whose samples clip), and a rejected GNSS vertical velocity is fused with its
  innovation clipped to the gate when the horizontal axes pass
  (``updateGnssVel``'s ``bad_acc_vz_rejected``).
- **Zero-velocity update** (``aid_sources/ZeroVelocityUpdate.cpp``): landed
  this period and the last, with no GNSS velocity fusion (EKF2's
  ``isVerticalVelocityAidingActive``), every 200 ms, velocity 0 with
  variance 0.2^2 m^2/s^2 on each axis, not gated.

Departures, one line each: the accelerometer noise density is the simulated
IMU's (EKF2_ACC_NOISE is a tuning 50x larger: the NEES is checkable); the
clipping limit is a configured full scale (PX4's driver reports clipping);
the accelerometer-bias gains are not zeroed while the accelerometer is bad
(EKF2 zeroes them and keeps P with a Joseph update).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from controller.model import atmosphere
from controller.model import measurements as M

__all__ = ["N_ERR", "STAT_NAMES", "CTL_NAMES", "update", "reset", "quat_dcm"]

N_ERR = 16
_EP, _EV, _ETH, _EBG, _EBA, _EBB = 0, 3, 6, 9, 12, 15

# ---- PX4 EKF2's constants (common.h, ZeroVelocityUpdate.cpp): not parameters there either ------------------
RESET_TIMEOUT_MAX = 7.0  # s, reset_timeout_max: a GNSS source rejected this long is reset to it
NO_AID_TIMEOUT_MAX = 1.0  # s, no_aid_timeout_max: a source not fused this long no longer aids
HGT_FUSION_TIMEOUT_MAX = 5.0  # s, hgt_fusion_timeout_max
BAD_ACC_RESET_DELAY = 0.5  # s, bad_acc_reset_delay_us
BADACC_PROBATION = 3.0  # s
BADACC_BIAS_PNOISE = 4.9  # m/s^2, the accelerometer noise while it is bad...
FILTER_UPDATE_PERIOD = 0.01  # s, ...per EKF2 prediction of this period: a density of 4.9 sqrt(0.01) m/s^2/sqrt(Hz)
VERT_INNOV_TEST_LIM = 3.0
VERT_INNOV_TEST_MIN = 1.0
BARO_MAX_INTERVAL = 0.2  # s, EKF2's BARO_MAX_INTERVAL
GNSS_PASS_TIME = 5.0  # s of good samples before GNSS fusion (re)starts (gps_checks_passing)
INNOV_FILTER_TAU = 0.5  # s, EKF2's aid-source innovation filter (updateAidSourceStatus)
ZVU_PERIOD = 0.2  # s
ZVU_OBS_VAR = 0.2 ** 2  # (m/s)^2, tilt aligned
RESET_VZ_VAR = 10.0  # (m/s)^2, resetVerticalVelocityToZero
_NEVER = -1e9  # s: "never happened"

# ---- the packed configuration -------------------------------------------------------------------------------
C_G2, C_A2, C_BG2, C_BA2, C_BB2 = 0, 1, 2, 3, 4
C_GPH, C_GPV, C_GV = 5, 6, 7  # GPS variances (C_GV: 3)
C_BARO = 10  # Pa^2
C_MAG = 11  # 3 variances
C_FIELD = 14  # 3, gauss NED
C_GRAV = 17
C_GATE_GPS_P, C_GATE_BARO, C_GATE_MAG = 18, 19, 20
C_P0 = 21  # 16 initial variances (the barometer's is used when its offset is set)
C_GATE_GPS_V = C_P0 + N_ERR
C_REQ_EPH, C_REQ_EPV, C_REQ_NSATS, C_REQ_SACC = C_GATE_GPS_V + 1, C_GATE_GPS_V + 2, C_GATE_GPS_V + 3, C_GATE_GPS_V + 4
C_GPS_CTRL = C_GATE_GPS_V + 5  # EKF2_GPS_CTRL bits: 1 horizontal position, 2 height, 4 velocity
C_BARO_CTRL = C_GATE_GPS_V + 6
C_CLIP = C_GATE_GPS_V + 7  # m/s^2: an accelerometer axis reading this much clips
NC = C_CLIP + 1

# ---- the working array --------------------------------------------------------------------------------------
W_P, W_V, W_Q, W_BG, W_BA, W_BB = 0, 3, 6, 10, 13, 16
W_T = 17  # time of the last IMU sample used
W_HELD = 18  # the last good IMU sample (gyro 3, accel 3), for a dropped one
W_FLAGS = 24  # bit 0: barometer offset set
W_CP, W_CV = 25, 28  # corrections applied since the start (position, velocity), for the history
W_HEAD, W_HN = 31, 32
W_OMEGA = 33  # (3) this period's mean corrected rate
W_TGPS = 36  # time of validity of the last GPS sample fused
W_NOW = 37  # s, the controller's time of this period (the update's t)
W_LANDED = 38  # 1: the vehicle is landed this period (the controller's land detector)
W_STATS = 40
STAT_NAMES = (
    "imu_dropped", "gps_dropped", "baro_dropped", "mag_dropped",  # non-finite or out-of-order samples
    "gps_rejected", "baro_rejected", "mag_rejected",  # innovation gate
    "gps_fused", "baro_fused", "mag_fused", "numeric_restores",
    "vel_test_ratio", "pos_horiz_test_ratio", "pos_vert_test_ratio", "hgt_test_ratio", "mag_test_ratio",
    "t_gps", "t_baro", "t_mag",  # s, simulated time of the last fusion of each
    "gps_last_rejected",  # 1: the last GPS sample with a fix failed the gate
    "zvu_fused", "resets", "clipped",  # zero-velocity updates, state resets, IMU samples that clipped
)
(S_IMU_D, S_GPS_D, S_BARO_D, S_MAG_D, S_GPS_R, S_BARO_R, S_MAG_R, S_GPS_F, S_BARO_F, S_MAG_F,
 S_NUM, S_VEL_TR, S_POSH_TR, S_POSV_TR, S_HGT_TR, S_MAG_TR, S_T_GPS, S_T_BARO, S_T_MAG,
 S_GPS_LAST_R, S_ZVU_F, S_RESETS, S_CLIPPED) = range(23)
N_STATS = 24
W_CTL = W_STATS + N_STATS
#: The control block: EKF2's control-status and fault flags, the times its logic runs on, resets, innovations.
CTL_NAMES = (
    "landed_prev",
    "t_gvel", "t_gpos", "t_ghgt", "t_baro", "t_zvu",  # s, last fusion of each aid source
    "t_baro_rx",  # s, the last good barometer sample
    "t_gps_rx", "t_gps_pass", "t_gps_fail",  # s, last GPS sample received, passing, failing the checks
    "gnss_vel", "gnss_pos", "gnss_hgt", "baro_hgt",  # 1: fusion active (EKF2 control_status)
    "baro_fault", "gnss_hgt_fault", "bad_acc_vertical", "bad_acc_clipping",  # EKF2 fault and status flags
    "t_bad_acc", "t_good_acc", "clip_time",  # s; clip_time: seconds of clipping in the last second (0 .. 1)
    "t_imu",  # s, the last IMU sample propagated (the attitude's age)
    "rst_xy", "rst_z", "rst_vxy", "rst_vz",  # reset counters (PX4 vehicle_local_position *_reset_counter)
    "d_x", "d_y", "d_z", "d_vx", "d_vy", "d_vz",  # the last reset of each: its change
    "nr_baro", "nr_ghgt", "nr_gvz", "t_nr_baro", "t_nr_ghgt", "t_nr_gvz",  # filtered normalised innovations (PX4 sign)
    "in_gpn", "in_gpe", "in_gpd", "in_gvn", "in_gve", "in_gvd", "in_baro",  # the latest innovations, m, m/s
    "tr_gvel", "tr_gpos", "tr_ghgt", "tr_baro", "tr_mag",  # the latest test ratios (EKF2's, squared form)
    "gnss_rejected_vel", "gnss_rejected_pos", "gnss_rejected_hgt", "baro_rejected",  # 1: the latest failed
)
N_CTL = 64
assert len(CTL_NAMES) <= N_CTL and len(STAT_NAMES) <= N_STATS
_K = {name: W_CTL + i for i, name in enumerate(CTL_NAMES)}
(K_LANDED_PREV, K_T_GVEL, K_T_GPOS, K_T_GHGT, K_T_BARO, K_T_ZVU, K_T_BARO_RX, K_T_GPS_RX, K_T_GPS_PASS, K_T_GPS_FAIL,
 K_GNSS_VEL, K_GNSS_POS, K_GNSS_HGT, K_BARO_HGT, K_BARO_FAULT, K_GNSS_HGT_FAULT, K_BAD_ACC, K_BAD_CLIP,
 K_T_BAD_ACC, K_T_GOOD_ACC, K_CLIP_TIME, K_T_IMU, K_RST_XY, K_RST_Z, K_RST_VXY, K_RST_VZ,
 K_DX, K_DY, K_DZ, K_DVX, K_DVY, K_DVZ, K_NR_BARO, K_NR_GHGT, K_NR_GVZ, K_T_NR_BARO, K_T_NR_GHGT, K_T_NR_GVZ,
 K_IN_GPN, K_IN_GPE, K_IN_GPD, K_IN_GVN, K_IN_GVE, K_IN_GVD, K_IN_BARO,
 K_TR_GVEL, K_TR_GPOS, K_TR_GHGT, K_TR_BARO, K_TR_MAG, K_REJ_GVEL, K_REJ_GPOS, K_REJ_GHGT, K_REJ_BARO) = (
    _K[n] for n in CTL_NAMES)
W_P_COV = W_CTL + N_CTL
HIST = 256  # control periods of history (0.5 s at 500 Hz)
HSTRIDE = 7  # t, p - corrections (3), v - corrections (3)
W_HIST = W_P_COV + N_ERR * N_ERR
NW = W_HIST + HIST * HSTRIDE
W_BACKUP = NW  # a copy of [0, W_HIST) taken before each update
NW_ALL = NW + W_HIST


# ---- quaternion helpers (Hamilton, [w, x, y, z], body to NED) -----------------------------------
@njit(cache=True)
def quat_dcm(w, o):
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
def reset(w, c, t, x):
    """Start from the state ``x`` at ``t``: position, velocity and attitude as given, biases zero."""
    w[:] = 0.0
    for i in range(3):
        w[W_P + i] = x[i]
        w[W_V + i] = x[3 + i]
    s0, s1, s2 = x[6], x[7], x[8]
    ss = s0 * s0 + s1 * s1 + s2 * s2
    w[W_Q] = (1.0 - ss) / (1.0 + ss)
    w[W_Q + 1] = 2.0 * s0 / (1.0 + ss)
    w[W_Q + 2] = 2.0 * s1 / (1.0 + ss)
    w[W_Q + 3] = 2.0 * s2 / (1.0 + ss)
    w[W_T] = t
    w[W_NOW] = t
    w[W_TGPS] = -1e300
    for i in (S_T_GPS, S_T_BARO, S_T_MAG):
        w[W_STATS + i] = _NEVER
    for k in (K_T_ZVU, K_T_GPS_FAIL, K_T_BAD_ACC, K_T_NR_BARO, K_T_NR_GHGT, K_T_NR_GVZ):
        w[k] = _NEVER
    # the aligned start: every source counts as just fused, GNSS as just passing its checks
    for k in (K_T_GVEL, K_T_GPOS, K_T_GHGT, K_T_BARO, K_T_BARO_RX, K_T_GPS_RX, K_T_GPS_PASS, K_T_GOOD_ACC, K_T_IMU):
        w[k] = t
    gps_ctrl = int(c[C_GPS_CTRL])
    w[K_GNSS_POS] = 1.0 if gps_ctrl & 1 else 0.0
    w[K_GNSS_HGT] = 1.0 if gps_ctrl & 2 else 0.0
    w[K_GNSS_VEL] = 1.0 if gps_ctrl & 4 else 0.0
    w[K_BARO_HGT] = 1.0 if c[C_BARO_CTRL] != 0.0 else 0.0
    for i in range(3):
        w[W_OMEGA + i] = x[9 + i]
    w[W_HELD + 5] = -c[C_GRAV]
    P = w[W_P_COV:W_P_COV + N_ERR * N_ERR].reshape((N_ERR, N_ERR))
    for i in range(N_ERR):
        P[i, i] = c[C_P0 + i]


# ---- covariance prediction ----------------------------------------------------------------------
@njit(cache=True)
def _predict_cov(P, R, f0, f1, f2, w0, w1, w2, dt, c, accel_var):
    """``P = F P F^T + Q`` with ``F = I + A dt`` (module docstring of ekf), exploiting the sparsity of ``A``;
    ``accel_var`` the accelerometer noise density squared of this period."""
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
        P[3 + i, 3 + i] += accel_var * dt
        P[6 + i, 6 + i] += c[C_G2] * dt
        P[9 + i, 9 + i] += c[C_BG2] * dt
        P[12 + i, 12 + i] += c[C_BA2] * dt
    P[15, 15] += c[C_BB2] * dt


# ---- scalar updates ---------------------------------------------------------------------------------
@njit(cache=True)
def _fuse(P, dx, h, z_minus_h, r, gate):
    """One scalar update ``z = h(x) + H dx``; returns the test ratio (> 1: rejected, nothing changed).

    ``gate <= 0``: not gated (EKF2's ``fuseDirectStateMeasurement``); the ratio is then against a gate of 1.
    """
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
    g2 = gate * gate if gate > 0.0 else 1.0
    ratio = y * y / (g2 * s)
    if not (s > 0.0) or not math.isfinite(ratio) or (gate > 0.0 and not ratio <= 1.0):
        return ratio if math.isfinite(ratio) else 1e30
    for i in range(n):
        k = ph[i] / s
        dx[i] += k * y
        for j in range(n):
            P[i, j] -= k * ph[j]
    return ratio


@njit(cache=True)
def _ratio(P, i, y, r, gate):
    """EKF2's test ratio of a direct measurement of error state ``i`` with innovation ``y`` (nothing fused)."""
    s = P[i, i] + r
    if not s > 0.0:
        return 1e30
    return y * y / (gate * gate * s)


@njit(cache=True)
def _inject(w, dx):
    """Move the error estimate into the nominal state (and the history's corrections); zero it."""
    for i in range(3):
        w[W_P + i] += dx[_EP + i]
        w[W_V + i] += dx[_EV + i]
        w[W_CP + i] += dx[_EP + i]
        w[W_CV + i] += dx[_EV + i]
        w[W_BG + i] += dx[_EBG + i]
        w[W_BA + i] += dx[_EBA + i]
    w[W_BB] += dx[_EBB]
    _quat_rotate_inplace(w, W_Q, dx[_ETH], dx[_ETH + 1], dx[_ETH + 2])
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
def _reset_state(w, P, i, delta, var):
    """EKF2's reset of error state ``i`` (position or velocity): the state moved by ``delta``, its variance
    ``var``, its correlations zeroed (``uncorrelateCovarianceSetVariance``)."""
    if i < 3:
        w[W_P + i] += delta
        w[W_CP + i] += delta
    else:
        w[W_V + i - 3] += delta
        w[W_CV + i - 3] += delta
    for j in range(N_ERR):
        P[i, j] = 0.0
        P[j, i] = 0.0
    P[i, i] = var


@njit(cache=True)
def _history_at(w, t):
    """Nominal position and velocity at time ``t`` (the nearest history entry, kept corrected)."""
    hist = w[W_HIST:W_HIST + HIST * HSTRIDE]
    n = int(w[W_HN])
    head = int(w[W_HEAD])  # the next slot to write: the newest is head - 1
    best = -1
    best_d = 1e300
    for j in range(n):
        slot = (head - 1 - j) % HIST
        d = abs(hist[slot * HSTRIDE] - t)
        if d < best_d:
            best_d = d
            best = slot
        elif d > best_d:
            break  # times fall monotonically going back
    out = np.empty(6)
    if best < 0:
        for i in range(3):
            out[i] = w[W_P + i]
            out[3 + i] = w[W_V + i]
        return out
    o = best * HSTRIDE
    for i in range(3):
        out[i] = hist[o + 1 + i] + w[W_CP + i]
        out[3 + i] = hist[o + 4 + i] + w[W_CV + i]
    return out


# ---- the vertical accelerometer's health ---------------------------------------------------------------
@njit(cache=True)
def _falling_likelihood(w, now):
    """EKF2's ``estimateInertialNavFallingLikelihood``: 0 low, 1 medium, 2 high (recent innovations only)."""
    fmin = np.zeros(2)  # baro, GNSS height
    flim = np.zeros(2)
    for j, (kr, kt, ka) in enumerate(((K_NR_BARO, K_T_NR_BARO, K_BARO_HGT), (K_NR_GHGT, K_T_NR_GHGT, K_GNSS_HGT))):
        if w[ka] != 0.0 and now - w[kt] < NO_AID_TIMEOUT_MAX:
            fmin[j] = 1.0 if w[kr] > VERT_INNOV_TEST_MIN else 0.0
            flim[j] = 1.0 if w[kr] > VERT_INNOV_TEST_LIM else 0.0
    high = (flim[0] != 0.0 and fmin[1] != 0.0) or (flim[1] != 0.0 and fmin[0] != 0.0)
    medium = flim[0] != 0.0 or flim[1] != 0.0
    if w[K_GNSS_VEL] != 0.0 and now - w[K_T_NR_GVZ] < NO_AID_TIMEOUT_MAX:
        vmin = w[K_NR_GVZ] > VERT_INNOV_TEST_MIN
        vlim = w[K_NR_GVZ] > VERT_INNOV_TEST_LIM
        high = high or (vlim and fmin[0] != 0.0) or (vmin and flim[0] != 0.0)
        medium = medium or vlim
    return 2 if high else (1 if medium else 0)


@njit(cache=True)
def _check_vertical_accel(w, now, dt, clipped):
    """EKF2's ``checkVerticalAccelerationHealth`` over a period of ``dt`` s (clipping counted in seconds)."""
    if clipped:
        w[K_CLIP_TIME] = min(w[K_CLIP_TIME] + dt, 1.0)
    else:
        w[K_CLIP_TIME] = max(w[K_CLIP_TIME] - dt, 0.0)
    w[K_BAD_CLIP] = 1.0 if w[K_CLIP_TIME] > 0.5 else 0.0
    likely = _falling_likelihood(w, now)
    bad = (w[K_CLIP_TIME] > 0.0 and likely >= 1) or likely == 2
    if bad:
        w[K_T_BAD_ACC] = now
    else:
        w[K_T_GOOD_ACC] = now
    if w[K_BAD_ACC] != 0.0:
        w[K_BAD_ACC] = 1.0 if now - w[K_T_BAD_ACC] < BADACC_PROBATION else 0.0
    else:
        w[K_BAD_ACC] = 1.0 if bad else 0.0


@njit(cache=True)
def _filter_innovation(w, k_ratio, k_time, value, now):
    """EKF2's ``innovation_filtered`` of a normalised innovation: low-passed with a 0.5 s time constant."""
    dt = min(max(now - w[k_time], 0.001), 1.0)
    alpha = dt / (dt + INNOV_FILTER_TAU)
    w[k_ratio] += alpha * (value - w[k_ratio])
    w[k_time] = now


@njit(cache=True)
def _count_reset(w, st, k_counter, k_delta, delta):
    w[k_counter] += 1.0
    w[k_delta] = delta
    st[S_RESETS] += 1.0


# ---- one control period ------------------------------------------------------------------------------
@njit(cache=True)
def update(w, c, meas, out):
    """Propagate over the period's IMU samples, fuse what arrived, run EKF2's checks, write the estimate (16)."""
    w[W_BACKUP:W_BACKUP + W_HIST] = w[0:W_HIST]
    st = w[W_STATS:W_STATS + N_STATS]
    P = w[W_P_COV:W_P_COV + N_ERR * N_ERR].reshape((N_ERR, N_ERR))
    g = c[C_GRAV]
    now = w[W_NOW]
    n = int(meas[M.M_N_IMU])
    flags = int(meas[M.M_FLAGS])
    t_total = 0.0
    sw0 = sw1 = sw2 = sf0 = sf1 = sf2 = 0.0
    used = 0
    clipped = False
    clip = c[C_CLIP]
    R = np.empty((3, 3))
    for i in range(n):
        o = M.M_IMU + i * M.IMU_STRIDE
        ti = meas[o]
        dt = ti - w[W_T]
        if math.isfinite(ti) and dt >= 1.0 and _finite(meas, o + 1, o + 7):
            # IMU samples again after a gap (an IMU off): propagation restarts here, the gap's motion unknown
            w[W_T] = ti
            for j in range(6):
                w[W_HELD + j] = meas[o + 1 + j]
            for j in range(3):
                P[3 + j, 3 + j] += BADACC_BIAS_PNOISE * BADACC_BIAS_PNOISE * FILTER_UPDATE_PERIOD * dt
                P[6 + j, 6 + j] += c[C_G2] * dt
            st[S_IMU_D] += 1.0
            continue
        if not (math.isfinite(ti) and dt > 0.0 and dt < 1.0):
            st[S_IMU_D] += 1.0
            continue
        if _finite(meas, o + 1, o + 7):
            for j in range(6):
                w[W_HELD + j] = meas[o + 1 + j]
            for j in range(3):
                if abs(meas[o + 4 + j]) >= clip:
                    clipped = True
                    st[S_CLIPPED] += 1.0
                    break
        else:
            st[S_IMU_D] += 1.0  # the interval is flown on the last good sample
        w0 = w[W_HELD] - w[W_BG]
        w1 = w[W_HELD + 1] - w[W_BG + 1]
        w2 = w[W_HELD + 2] - w[W_BG + 2]
        f0 = w[W_HELD + 3] - w[W_BA]
        f1 = w[W_HELD + 4] - w[W_BA + 1]
        f2 = w[W_HELD + 5] - w[W_BA + 2]
        _quat_dcm_into(w, W_Q, R)
        for j in range(3):
            a = R[j, 0] * f0 + R[j, 1] * f1 + R[j, 2] * f2 + (g if j == 2 else 0.0)
            w[W_P + j] += w[W_V + j] * dt + 0.5 * a * dt * dt
            w[W_V + j] += a * dt
        _quat_rotate_inplace(w, W_Q, w0 * dt, w1 * dt, w2 * dt)
        w[W_T] = ti
        t_total += dt
        sw0 += w0 * dt
        sw1 += w1 * dt
        sw2 += w2 * dt
        sf0 += f0 * dt
        sf1 += f1 * dt
        sf2 += f2 * dt
        used += 1
    _quat_dcm_into(w, W_Q, R)
    if used > 0:
        inv = 1.0 / t_total
        w[K_T_IMU] = w[W_T]
        _check_vertical_accel(w, now, t_total, clipped)
        accel_var = c[C_A2]
        if w[K_BAD_ACC] != 0.0 or clipped:
            accel_var = BADACC_BIAS_PNOISE * BADACC_BIAS_PNOISE * FILTER_UPDATE_PERIOD
        _predict_cov(P, R, sf0 * inv, sf1 * inv, sf2 * inv, sw0 * inv, sw1 * inv, sw2 * inv, t_total, c, accel_var)
        w[W_OMEGA] = sw0 * inv
        w[W_OMEGA + 1] = sw1 * inv
        w[W_OMEGA + 2] = sw2 * inv
        # history: one entry per period, stored without the corrections made so far
        head = int(w[W_HEAD])
        o = W_HIST + head * HSTRIDE
        w[o] = w[W_T]
        for j in range(3):
            w[o + 1 + j] = w[W_P + j] - w[W_CP + j]
            w[o + 4 + j] = w[W_V + j] - w[W_CV + j]
        w[W_HEAD] = (head + 1) % HIST
        w[W_HN] = min(w[W_HN] + 1.0, float(HIST))
    if now - w[K_T_IMU] <= 1.0:  # no IMU sample for a second: EKF2 has stopped, and so does the fusion
        _fuse_sensors(w, c, meas, st, P, R, flags, now)
    else:  # (bad samples are still counted)
        for new, present, o, size, i_dropped in ((M.NEW_BARO, M.PRESENT_BARO, M.M_BARO, 3, S_BARO_D),
                                                 (M.NEW_MAG, M.PRESENT_MAG, M.M_MAG, 4, S_MAG_D),
                                                 (M.NEW_GPS, M.PRESENT_GPS, M.M_GPS, M.GPS_SIZE, S_GPS_D)):
            if flags & new and flags & present and not _finite(meas, o, o + size):
                st[i_dropped] += 1.0
    # a numerical failure: back to the state before this update
    ok = _finite(w, 0, W_STATS)
    for i in range(N_ERR):
        ok = ok and P[i, i] > 0.0 and math.isfinite(P[i, i])
    if not ok:
        stats = st.copy()
        w[0:W_HIST] = w[W_BACKUP:W_BACKUP + W_HIST]
        w[W_STATS:W_STATS + N_STATS] = stats
        st[S_NUM] += 1.0
    w[K_LANDED_PREV] = w[W_LANDED]
    # the estimate in the plant-state layout
    for i in range(3):
        out[i] = w[W_P + i]
        out[3 + i] = w[W_V + i]
        out[9 + i] = w[W_OMEGA + i]
    q0, q1, q2, q3 = w[W_Q], w[W_Q + 1], w[W_Q + 2], w[W_Q + 3]
    if q0 < 0.0:
        q0, q1, q2, q3 = -q0, -q1, -q2, -q3
    out[6] = q1 / (1.0 + q0)
    out[7] = q2 / (1.0 + q0)
    out[8] = q3 / (1.0 + q0)
    for i in range(12, 16):
        out[i] = 0.0
    return used


@njit(cache=True)
def _fuse_sensors(w, c, meas, st, P, R, flags, now):
    """The aid sources of one period: barometer, magnetometer, GNSS, the height checks, the zero-velocity update."""
    dx = np.zeros(N_ERR)
    h = np.zeros(N_ERR)
    # EKF2's isHeightResetRequired: every active height source failing, or the vertical accelerometer bad
    t_hgt = max(w[K_T_BARO] if w[K_BARO_HGT] != 0.0 else _NEVER, w[K_T_GHGT] if w[K_GNSS_HGT] != 0.0 else _NEVER)
    reset_hgt = now - w[K_T_GOOD_ACC] > BAD_ACC_RESET_DELAY or now - t_hgt > HGT_FUSION_TIMEOUT_MAX
    gnss_ref = w[K_GNSS_HGT] != 0.0  # EKF2_HGT_REF 1 (GNSS); the barometer when GNSS height is stopped
    # barometer
    if flags & M.NEW_BARO and flags & M.PRESENT_BARO:
        o = M.M_BARO
        pa = meas[o + M.B_PRESSURE]
        if not (_finite(meas, o, o + 3) and pa > 0.0):
            st[S_BARO_D] += 1.0
        else:
            hb = atmosphere.pressure_altitude(pa)
            rho = pa / (atmosphere.R_AIR * atmosphere.temperature(hb))
            sd_m = math.sqrt(c[C_BARO]) / (rho * atmosphere.G0)
            w[K_T_BARO_RX] = now
            if w[K_BARO_HGT] == 0.0 and w[K_BARO_FAULT] == 0.0 and c[C_BARO_CTRL] != 0.0 and not reset_hgt:
                w[K_BARO_HGT] = 1.0  # data again: baro height fusion starts (the offset keeps its estimate)
                w[K_T_BARO] = now
            if int(w[W_FLAGS]) & 1 == 0:
                w[W_BB] = hb + w[W_P + 2]
                P[15, 15] = c[C_P0 + 15]
                w[W_FLAGS] = float(int(w[W_FLAGS]) | 1)
            elif reset_hgt and not gnss_ref and w[K_BARO_FAULT] == 0.0:
                delta = (w[W_BB] - hb) - w[W_P + 2]
                _reset_state(w, P, 2, delta, sd_m * sd_m)
                _count_reset(w, st, K_RST_Z, K_DZ, delta)
                _reset_vz_unaided(w, st, P)
                w[K_BARO_HGT] = 1.0
                w[K_T_BARO] = now
            elif w[K_BARO_HGT] != 0.0:
                h[:] = 0.0
                h[_EP + 2] = -1.0
                h[_EBB] = 1.0
                y = hb - (-w[W_P + 2] + w[W_BB])
                s = P[2, 2] - 2.0 * P[2, 15] + P[15, 15] + sd_m * sd_m
                w[K_IN_BARO] = y
                _filter_innovation(w, K_NR_BARO, K_T_NR_BARO, y / math.sqrt(s) if s > 0.0 else 0.0, now)
                ratio = _fuse(P, dx, h, y, sd_m * sd_m, c[C_GATE_BARO])
                st[S_HGT_TR] = math.sqrt(ratio)
                w[K_TR_BARO] = ratio
                rejected = ratio > 1.0
                w[K_REJ_BARO] = 1.0 if rejected else 0.0
                if not rejected:
                    w[K_T_BARO] = now
                elif now - w[K_T_BARO] > HGT_FUSION_TIMEOUT_MAX and not reset_hgt:
                    w[K_BARO_HGT] = 0.0  # failing while another height source works: faulty (EKF2's baro_fault)
                    w[K_BARO_FAULT] = 1.0
                _account(w, dx, st, rejected, S_BARO_R, S_BARO_F, S_T_BARO, meas[o])
    # magnetometer
    if flags & M.NEW_MAG and flags & M.PRESENT_MAG:
        o = M.M_MAG
        if not _finite(meas, o, o + 4):
            st[S_MAG_D] += 1.0
        else:
            _quat_dcm_into(w, W_Q, R)
            e0, e1, e2 = c[C_FIELD], c[C_FIELD + 1], c[C_FIELD + 2]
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
                ratio = _fuse(P, dx, h, meas[o + 1 + i] - mb[i], c[C_MAG + i], c[C_GATE_MAG])
                worst = max(worst, ratio)
                rejected = rejected or ratio > 1.0
            st[S_MAG_TR] = math.sqrt(worst)
            w[K_TR_MAG] = worst
            _account(w, dx, st, rejected, S_MAG_R, S_MAG_F, S_T_MAG, meas[o])
    # GNSS
    if flags & M.NEW_GPS and flags & M.PRESENT_GPS:
        o = M.M_GPS
        if not _finite(meas, o, o + M.GPS_SIZE):
            st[S_GPS_D] += 1.0
        elif meas[o] > w[W_TGPS]:
            w[W_TGPS] = meas[o]
            w[K_T_GPS_RX] = now
            good = (meas[o + M.G_FIX] >= M.GPS_FIX_3D and meas[o + M.G_EPH] <= c[C_REQ_EPH]
                    and meas[o + M.G_EPV] <= c[C_REQ_EPV] and meas[o + M.G_SATS] >= c[C_REQ_NSATS])
            if good:
                w[K_T_GPS_PASS] = now
                _fuse_gnss(w, c, meas, st, P, dx, h, now, reset_hgt and gnss_ref)
            else:
                w[K_T_GPS_FAIL] = now
    # GNSS fusion stops when no good sample has come for reset_timeout_max ("GNSS quality poor", "data stopped")
    if now - w[K_T_GPS_PASS] > RESET_TIMEOUT_MAX:
        w[K_GNSS_VEL] = w[K_GNSS_POS] = w[K_GNSS_HGT] = 0.0
    # a barometer that stops sending is stopped until it comes back (EKF2: 2 BARO_MAX_INTERVAL without data)
    if w[K_BARO_HGT] != 0.0 and now - w[K_T_BARO_RX] > 2.0 * BARO_MAX_INTERVAL:
        w[K_BARO_HGT] = 0.0
    # zero-velocity update while landed, without GNSS velocity fusion
    if (w[W_LANDED] != 0.0 and w[K_LANDED_PREV] != 0.0 and w[K_GNSS_VEL] == 0.0
            and now - w[K_T_ZVU] >= ZVU_PERIOD - 1e-9):
        for i in range(3):
            h[:] = 0.0
            h[_EV + i] = 1.0
            _fuse(P, dx, h, 0.0 - w[W_V + i], ZVU_OBS_VAR, 0.0)
            _inject(w, dx)
        w[K_T_ZVU] = now
        st[S_ZVU_F] += 1.0


@njit(cache=True)
def _reset_vz_unaided(w, st, P):
    """After a height reset with no vertical velocity aiding: the vertical velocity to 0 (EKF2's
    ``resetVerticalVelocityToZero``)."""
    if w[K_GNSS_VEL] == 0.0:
        dv = -w[W_V + 2]
        _reset_state(w, P, 5, dv, RESET_VZ_VAR)
        _count_reset(w, st, K_RST_VZ, K_DVZ, dv)


@njit(cache=True)
def _fuse_gnss(w, c, meas, st, P, dx, h, now, reset_hgt):
    """A good GNSS sample: the velocity, horizontal position and height aid sources (EKF2's gps_control)."""
    o = M.M_GPS
    gps_ctrl = int(c[C_GPS_CTRL])
    past = _history_at(w, meas[o])
    y = np.empty(6)
    r = np.empty(6)
    for i in range(6):
        y[i] = meas[o + 1 + i] - past[i]
        r[i] = (c[C_GPV] if i == 2 else c[C_GPH]) if i < 3 else c[C_GV + i - 3]
    gate_p, gate_v = c[C_GATE_GPS_P], c[C_GATE_GPS_V]
    for i in range(3):
        w[K_IN_GPN + i] = -y[i]  # EKF2's sign: the state minus the measurement
        w[K_IN_GVN + i] = -y[3 + i]
    tr = np.empty(6)
    for i in range(6):
        tr[i] = _ratio(P, i, y[i], r[i], gate_v if i >= 3 else gate_p)
    _filter_innovation(w, K_NR_GVZ, K_T_NR_GVZ, -y[5] / math.sqrt(P[5, 5] + r[5]), now)
    _filter_innovation(w, K_NR_GHGT, K_T_NR_GHGT, -y[2] / math.sqrt(P[2, 2] + r[2]), now)
    tr_vel = max(tr[3], max(tr[4], tr[5]))
    tr_pos = max(tr[0], tr[1])
    w[K_TR_GVEL] = tr_vel
    w[K_TR_GPOS] = tr_pos
    w[K_TR_GHGT] = tr[2]
    st[S_VEL_TR] = math.sqrt(tr_vel)
    st[S_POSH_TR] = math.sqrt(tr_pos)
    st[S_POSV_TR] = math.sqrt(tr[2])
    passing = now - w[K_T_GPS_FAIL] > GNSS_PASS_TIME
    # velocity (3D; a rejected vertical axis with a bad vertical accelerometer is clipped to the gate and fused)
    vel_ok = tr_vel <= 1.0
    if not vel_ok and w[K_BAD_ACC] != 0.0 and tr[5] > 1.0 and tr[3] <= 1.0 and tr[4] <= 1.0 \
            and math.sqrt(r[5]) < c[C_REQ_SACC]:
        lim = gate_v * math.sqrt(P[5, 5] + r[5])
        y[5] = min(max(y[5], -lim), lim)
        vel_ok = True
    # start (again): fuse when the test passes, else reset to the sample
    starting_vel = w[K_GNSS_VEL] == 0.0 and (gps_ctrl & 4) != 0 and passing
    starting_pos = w[K_GNSS_POS] == 0.0 and (gps_ctrl & 1) != 0 and passing
    starting_hgt = w[K_GNSS_HGT] == 0.0 and w[K_GNSS_HGT_FAULT] == 0.0 and (gps_ctrl & 2) != 0 and passing
    fused_any = False
    # horizontal position, then height, then velocity: the order of the sequential updates is the filter's own
    if w[K_GNSS_POS] != 0.0 or starting_pos:
        if tr_pos <= 1.0:
            for i in range(2):
                h[:] = 0.0
                h[i] = 1.0
                _fuse(P, dx, h, y[i], r[i], 0.0)
            w[K_T_GPOS] = now
            w[K_GNSS_POS] = 1.0
            fused_any = True
        elif starting_pos or now - w[K_T_GPOS] > RESET_TIMEOUT_MAX:
            _inject(w, dx)
            for i in range(2):
                _reset_state(w, P, i, y[i], r[i])
            _count_reset(w, st, K_RST_XY, K_DX, y[0])
            w[K_DY] = y[1]
            w[K_T_GPOS] = now
            w[K_GNSS_POS] = 1.0
        w[K_REJ_GPOS] = 1.0 if tr_pos > 1.0 else 0.0
    if w[K_GNSS_HGT] != 0.0 or starting_hgt:
        if reset_hgt:  # EKF2's height reset to the reference: GNSS
            _inject(w, dx)
            _reset_state(w, P, 2, y[2], r[2])
            _count_reset(w, st, K_RST_Z, K_DZ, y[2])
            w[K_T_GHGT] = now
        elif tr[2] <= 1.0:
            h[:] = 0.0
            h[2] = 1.0
            _fuse(P, dx, h, y[2], r[2], 0.0)
            w[K_T_GHGT] = now
            w[K_GNSS_HGT] = 1.0
            fused_any = True
        elif not starting_hgt and now - w[K_T_GHGT] > HGT_FUSION_TIMEOUT_MAX:
            w[K_GNSS_HGT] = 0.0  # failing while another height source works: stopped, faulty
            w[K_GNSS_HGT_FAULT] = 1.0
        elif starting_hgt:
            _inject(w, dx)
            _reset_state(w, P, 2, y[2], r[2])
            _count_reset(w, st, K_RST_Z, K_DZ, y[2])
            w[K_T_GHGT] = now
            w[K_GNSS_HGT] = 1.0
        w[K_REJ_GHGT] = 1.0 if tr[2] > 1.0 else 0.0
    if w[K_GNSS_VEL] != 0.0 or starting_vel:
        if vel_ok:
            for i in range(3, 6):
                h[:] = 0.0
                h[i] = 1.0
                _fuse(P, dx, h, y[i], r[i], 0.0)
            w[K_T_GVEL] = now
            w[K_GNSS_VEL] = 1.0
            fused_any = True
        elif starting_vel or now - w[K_T_GVEL] > RESET_TIMEOUT_MAX:
            _inject(w, dx)
            for i in range(3, 6):
                _reset_state(w, P, i, y[i], r[i])
            _count_reset(w, st, K_RST_VXY, K_DVX, y[3])
            w[K_DVY] = y[4]
            _count_reset(w, st, K_RST_VZ, K_DVZ, y[5])
            w[K_T_GVEL] = now
            w[K_GNSS_VEL] = 1.0
        w[K_REJ_GVEL] = 1.0 if not vel_ok else 0.0
    rejected = not fused_any or tr_pos > 1.0 or tr[2] > 1.0 or not vel_ok
    st[S_GPS_LAST_R] = 1.0 if rejected else 0.0
    _account(w, dx, st, rejected, S_GPS_R, S_GPS_F, S_T_GPS, meas[o])
