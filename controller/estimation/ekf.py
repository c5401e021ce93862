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
``s_ba``, ``s_bb`` the bias random walks (``s_a`` is PX4's bad-accelerometer
noise while the accelerometer is declared bad or clips). **Updates**,
sequential scalar updates behind each aid source's innovation test
(``innovation^2 > gate^2 S`` rejects the sample and counts it, PX4 EKF2's
gates), the error injected into the nominal state after each sensor:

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

**PX4 EKF2's checks, resets and constraints** (:mod:`controller.estimation.ekf_kernel`
says which EKF2 file each follows): the GNSS quality checks and the start and
stop of GNSS fusion, the reset to GNSS after ``reset_timeout_max`` (7 s) of
rejected samples, the height reset when every height source fails or the
vertical accelerometer is bad, the bad-accelerometer detection, and the
zero-velocity update while landed (``update(..., landed=True)``, from the
controller's land detector). :meth:`Ekf.health` is the
:class:`~controller.estimation.health.EstimatorHealth` snapshot: EKF2's
validity flags (a position not fused for ``EKF2_NOAID_TOUT`` is not valid),
accuracies, test ratios and status flags.

**Start**: :meth:`Ekf.reset` takes the state handed to it (the aligned start
a controller process has from its first message: position, velocity and
attitude as given, biases zero) with small initial uncertainties, then the
filter runs on the sensors only; the message's true state is never read
again. **Bad input**: a sample with a non-finite value (or an IMU time that
does not advance) is dropped and counted, never propagated; a numerical
failure restores the state before the update and is counted.

The noise defaults of :class:`EkfConfig` are the simulated sensors' parameters
(``sitl.sensors``): a filter told the true noise is the one whose NEES
can be checked. The fields PX4 has are PX4's parameters (``EKF2_*`` names,
units, defaults, bounds: :func:`controller.params.param_table`). Every update
is one numba kernel call on preallocated arrays
(:mod:`controller.estimation.ekf_kernel`).

Over 500 lines: one filter, its numba kernels (predict, the four fusions, the delayed-state buffer)
share the state and covariance layout defined here; apart they would each restate it.

"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.estimation import ekf_kernel as K
from controller.estimation.health import EstimatorHealth
from controller.model.geomagnetic import dipole_field_ned
from controller.model.home import DEFAULT_HOME
from controller.params import check_fields, param

__all__ = ["EkfConfig", "Ekf", "N_ERR", "STAT_NAMES"]

N_ERR = K.N_ERR
STAT_NAMES = K.STAT_NAMES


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
    accel_clip: float = 0.999 * 16.0 * 9.80665  # m/s^2, an axis reading this much clips (the IMU's 16 g)
    home_lat: float = DEFAULT_HOME[0]  # deg, where the earth field is predicted (the dipole's)
    home_lon: float = DEFAULT_HOME[1]  # deg
    gravity: float = 9.81  # m/s^2, along +z NED (the plant's)
    init_pos_sigma: float = 0.01  # m, 1-sigma at the aligned start
    init_vel_sigma: float = 0.01  # m/s
    init_att_sigma: float = 0.002  # rad
    init_baro_sigma: float = 0.1  # m, of the barometer offset set from its first sample
    # ---- PX4's parameters (EKF2_*: names, units, defaults, bounds of PX4 v1.15)
    gps_p_gate: float = param(5.0, "EKF2_GPS_P_GATE", 1.0, 10.0, "SD", "GNSS position innovation gate")
    gps_v_gate: float = param(5.0, "EKF2_GPS_V_GATE", 1.0, 10.0, "SD", "GNSS velocity innovation gate")
    baro_gate: float = param(5.0, "EKF2_BARO_GATE", 1.0, 10.0, "SD", "barometer height innovation gate")
    mag_gate: float = param(3.0, "EKF2_MAG_GATE", 1.0, 10.0, "SD", "magnetometer innovation gate")
    noaid_tout: float = param(5000000.0, "EKF2_NOAID_TOUT", 500000.0, 10000000.0, "us",
                             "position not fused this long: no longer valid", integer=True)
    req_eph: float = param(3.0, "EKF2_REQ_EPH", 2.0, 100.0, "m", "GNSS used only with eph below this")
    req_epv: float = param(5.0, "EKF2_REQ_EPV", 2.0, 100.0, "m", "GNSS used only with epv below this")
    req_nsats: float = param(6.0, "EKF2_REQ_NSATS", 4.0, 12.0, "", "GNSS used only with this many satellites",
                            integer=True)
    req_sacc: float = param(0.5, "EKF2_REQ_SACC", 0.5, 5.0, "m/s",
                           "a bad-accelerometer vertical GNSS velocity is used below this accuracy")
    gps_ctrl: float = param(7.0, "EKF2_GPS_CTRL", 0.0, 15.0, "",
                           "GNSS aiding: 1 horizontal position, 2 height, 4 velocity (bit mask)", integer=True)
    baro_ctrl: float = param(1.0, "EKF2_BARO_CTRL", 0.0, 1.0, "", "barometer height fusion: 0 off, 1 on",
                            integer=True)

    def __post_init__(self) -> None:
        check_fields(self, signed=("home_lat", "home_lon"),
                     positive=("gyro_noise", "accel_noise", "gps_pos_noise_h", "gps_pos_noise_v", "gps_vel_noise",
                               "baro_noise", "mag_noise", "gravity", "gps_p_gate", "gps_v_gate", "baro_gate",
                               "mag_gate", "noaid_tout", "accel_clip",
                               "init_pos_sigma", "init_vel_sigma", "init_att_sigma", "init_baro_sigma"))

    @property
    def noaid_timeout_s(self) -> float:
        """``EKF2_NOAID_TOUT`` in seconds."""
        return self.noaid_tout * 1e-6


def _pack(cfg: EkfConfig) -> np.ndarray:
    c = np.zeros(K.NC)
    c[K.C_G2] = cfg.gyro_noise ** 2
    c[K.C_A2] = cfg.accel_noise ** 2
    c[K.C_BG2] = cfg.gyro_bias_noise ** 2
    c[K.C_BA2] = cfg.accel_bias_noise ** 2
    c[K.C_BB2] = cfg.baro_bias_noise ** 2
    c[K.C_GPH] = cfg.gps_pos_noise_h ** 2
    c[K.C_GPV] = cfg.gps_pos_noise_v ** 2
    c[K.C_GV:K.C_GV + 3] = np.square(cfg.gps_vel_noise)
    c[K.C_BARO] = cfg.baro_noise ** 2
    c[K.C_MAG:K.C_MAG + 3] = np.square(cfg.mag_noise)
    c[K.C_FIELD:K.C_FIELD + 3] = dipole_field_ned(cfg.home_lat, cfg.home_lon)
    c[K.C_GRAV] = cfg.gravity
    c[K.C_GATE_GPS_P], c[K.C_GATE_BARO], c[K.C_GATE_MAG] = cfg.gps_p_gate, cfg.baro_gate, cfg.mag_gate
    c[K.C_GATE_GPS_V] = cfg.gps_v_gate
    c[K.C_REQ_EPH], c[K.C_REQ_EPV], c[K.C_REQ_NSATS], c[K.C_REQ_SACC] = (cfg.req_eph, cfg.req_epv, cfg.req_nsats,
                                                                         cfg.req_sacc)
    c[K.C_GPS_CTRL] = cfg.gps_ctrl
    c[K.C_BARO_CTRL] = cfg.baro_ctrl
    c[K.C_CLIP] = cfg.accel_clip
    p0 = np.concatenate([np.full(3, cfg.init_pos_sigma), np.full(3, cfg.init_vel_sigma),
                         np.full(3, cfg.init_att_sigma), np.full(3, cfg.gyro_bias_init),
                         np.full(3, cfg.accel_bias_init), [cfg.init_baro_sigma]])
    c[K.C_P0:K.C_P0 + N_ERR] = p0 ** 2
    return c


def _part(start: int, n: int, doc: str) -> property:
    """A read-only property: a copy of ``n`` entries of the working array from ``start``."""
    return property(lambda self: self._w[start:start + n].copy(), doc=doc)


def _age(now: float, then: float) -> float:
    return min(now - then, 1e9)


class Ekf:
    """The error-state EKF as an :class:`~controller.estimation.base.Estimator` (module docstring)."""

    name = "ekf"
    needs_measurements = True

    def __init__(self, config: EkfConfig = EkfConfig()) -> None:
        self.config = config
        self._c = _pack(config)
        self._w = np.zeros(K.NW_ALL)
        self._out = np.zeros(16)
        self.t = math.nan

    def reset(self, t: float, x: np.ndarray) -> None:
        """Start from the state ``x`` at ``t`` (the aligned start), biases zero (module docstring)."""
        x = np.ascontiguousarray(x, dtype=np.float64)
        if x.shape != (16,) or not np.all(np.isfinite(x[:12])) or not math.isfinite(t):
            raise ValueError("the EKF starts from a finite state (16,) at a finite time")
        K.reset(self._w, self._c, float(t), x)
        self._out[:] = x
        self._out[12:] = 0.0
        self.t = float(t)

    def update(self, t: float, x: np.ndarray, meas: np.ndarray | None = None, landed: bool = False) -> np.ndarray:
        """The estimate (16, the plant-state layout; thrust and torque 0: not estimated) after the period's samples.

        ``x`` (the message's true state) is not read. ``landed``: the vehicle
        rests on the ground this period (the zero-velocity update may apply).
        The returned array is reused by the next call: copy what you keep.
        """
        if meas is None:
            raise ValueError("the EKF runs on sensor samples: the state came without any "
                             "(start the simulator with --sensors)")
        w = self._w
        w[K.W_NOW] = t
        w[K.W_LANDED] = 1.0 if landed else 0.0
        K.update(w, self._c, meas, self._out)
        self.t = float(t)
        return self._out

    # ---- what it believes ------------------------------------------------------------------------
    @property
    def estimate(self) -> np.ndarray:
        return self._out.copy()

    @property
    def covariance(self) -> np.ndarray:
        """The error-state covariance (16, 16): dp, dv, dth (body), db_g, db_a, db_b."""
        return self._w[K.W_P_COV:K.W_P_COV + N_ERR * N_ERR].reshape(N_ERR, N_ERR).copy()

    quaternion = _part(K.W_Q, 4, "The attitude, Hamilton ``[w, x, y, z]``, body FRD to NED.")
    gyro_bias = _part(K.W_BG, 3, "The gyro bias, rad/s.")
    accel_bias = _part(K.W_BA, 3, "The accelerometer bias, m/s^2.")

    @property
    def baro_offset(self) -> float:
        return float(self._w[K.W_BB])

    @property
    def stats(self) -> dict[str, float]:
        """Counters (dropped, rejected, fused samples), the latest reported test ratios, last fusion times."""
        s = self._w[K.W_STATS:K.W_STATS + len(STAT_NAMES)]
        return {name: float(v) for name, v in zip(STAT_NAMES, s)}

    @property
    def control(self) -> dict[str, float]:
        """The control block (:data:`controller.estimation.ekf_kernel.CTL_NAMES`): flags, times, resets."""
        s = self._w[K.W_CTL:K.W_CTL + len(K.CTL_NAMES)]
        return {name: float(v) for name, v in zip(K.CTL_NAMES, s)}

    def health(self) -> EstimatorHealth:
        """EKF2's validity, accuracy and status now (:class:`~controller.estimation.health.EstimatorHealth`).

        As EKF2 (``ekf_helper.cpp``): the horizontal velocity is valid while a
        GNSS velocity or position has been fused within ``EKF2_NOAID_TOUT``,
        the height while a height source is on (or was fused within it), the
        vertical velocity while GNSS velocity fusion is on or the height is
        valid; eph is ``sqrt(P_n + P_e)``, and while the source has not been
        fused for EKF2's no-aid timeout (1 s) its latest innovation is the
        floor (``get_ekf_lpos_accuracy``). Departure: the horizontal position
        is valid only while a position itself has been fused within
        ``EKF2_NOAID_TOUT`` (EKF2 also counts velocity aiding, which keeps a
        position "valid" whose own measurement has been rejected for good),
        and its innovation floors eph whenever it has not been fused for 1 s.
        """
        w = self._w
        k = K
        now = self.t if math.isfinite(self.t) else float(w[k.W_NOW])
        P = w[k.W_P_COV:k.W_P_COV + N_ERR * N_ERR].reshape(N_ERR, N_ERR)
        tout = self.config.noaid_timeout_s
        noaid = k.NO_AID_TIMEOUT_MAX
        gnss_vel, gnss_pos = bool(w[k.K_GNSS_VEL]), bool(w[k.K_GNSS_POS])
        gps_hgt, baro_hgt = bool(w[k.K_GNSS_HGT]), bool(w[k.K_BARO_HGT])
        since_pos = _age(now, float(w[k.K_T_GPOS]))
        since_vel = _age(now, float(w[k.K_T_GVEL]))
        t_hgt = max(w[k.K_T_GHGT], w[k.K_T_BARO])
        since_hgt = _age(now, float(t_hgt))
        since_imu = _age(now, float(w[k.K_T_IMU]))
        attitude_valid = bool(since_imu < 1.0)  # PX4 commander: an attitude older than 1 s is invalid
        dead_reckoning = bool(since_pos > noaid and since_vel > noaid)
        xy_valid = bool(since_pos <= tout and attitude_valid)
        v_xy_valid = bool(min(since_pos, since_vel) <= tout and attitude_valid)
        z_valid = bool(((gps_hgt or baro_hgt) or since_hgt <= tout) and attitude_valid)
        v_z_valid = bool((gnss_vel or z_valid or since_vel <= tout) and attitude_valid)
        eph = math.sqrt(max(float(P[0, 0] + P[1, 1]), 0.0))
        evh = math.sqrt(max(float(P[3, 3] + P[4, 4]), 0.0))
        epv = math.sqrt(max(float(P[2, 2]), 0.0))
        evv = math.sqrt(max(float(P[5, 5]), 0.0))
        if since_pos > noaid and gnss_pos:
            eph = max(eph, math.hypot(float(w[k.K_IN_GPN]), float(w[k.K_IN_GPE])))
        if since_vel > noaid and gnss_vel:
            evh = max(evh, math.hypot(float(w[k.K_IN_GVN]), float(w[k.K_IN_GVE])))
            evv = max(evv, abs(float(w[k.K_IN_GVD])))
        if since_hgt > noaid:
            epv = max(epv, abs(float(w[k.K_IN_GPD] if gps_hgt else w[k.K_IN_BARO])))
        nan = math.nan
        r = lambda key, on: math.sqrt(float(w[key])) if on else nan  # noqa: E731
        return EstimatorHealth(
            t=now, xy_valid=xy_valid, z_valid=z_valid, v_xy_valid=v_xy_valid, v_z_valid=v_z_valid,
            global_valid=xy_valid and z_valid, attitude_valid=attitude_valid,
            eph=eph, epv=epv, evh=evh, evv=evv,
            vel_test_ratio=r(k.K_TR_GVEL, gnss_vel), pos_test_ratio=r(k.K_TR_GPOS, gnss_pos),
            hgt_test_ratio=r(k.K_TR_GHGT, True) if gps_hgt else r(k.K_TR_BARO, baro_hgt),
            baro_test_ratio=r(k.K_TR_BARO, baro_hgt), mag_test_ratio=math.sqrt(float(w[k.K_TR_MAG])),
            cs_gnss_vel=gnss_vel, cs_gnss_pos=gnss_pos, cs_gps_hgt=gps_hgt, cs_baro_hgt=baro_hgt,
            cs_inertial_dead_reckoning=dead_reckoning, cs_vehicle_at_rest=bool(w[k.W_LANDED]),
            cs_baro_fault=bool(w[k.K_BARO_FAULT]), cs_gnss_hgt_fault=bool(w[k.K_GNSS_HGT_FAULT]),
            fs_bad_acc_vertical=bool(w[k.K_BAD_ACC]), fs_bad_acc_clipping=bool(w[k.K_BAD_CLIP]),
            reject_hor_vel=bool(w[k.K_REJ_GVEL]), reject_hor_pos=bool(w[k.K_REJ_GPOS]),
            reject_ver_pos=bool(w[k.K_REJ_GHGT]), reject_baro=bool(w[k.K_REJ_BARO]),
            xy_reset_counter=int(w[k.K_RST_XY]), z_reset_counter=int(w[k.K_RST_Z]),
            vxy_reset_counter=int(w[k.K_RST_VXY]), vz_reset_counter=int(w[k.K_RST_VZ]),
            delta_xy=(float(w[k.K_DX]), float(w[k.K_DY])), delta_z=float(w[k.K_DZ]),
            delta_vxy=(float(w[k.K_DVX]), float(w[k.K_DVY])), delta_vz=float(w[k.K_DVZ]),
            since_gnss_pos=since_pos, since_gnss_vel=since_vel, since_height=since_hgt, since_imu=since_imu,
        )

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
        Rh = K.quat_dcm(self._w, K.W_Q)
        E = Rh.T @ R
        ang = math.acos(min(1.0, max(-1.0, 0.5 * (np.trace(E) - 1.0))))
        v = np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
        th = v * (0.5 * ang / math.sin(ang)) if ang > 1e-9 else 0.5 * v
        return np.concatenate([x_true[0:3] - self._w[K.W_P:K.W_P + 3], x_true[3:6] - self._w[K.W_V:K.W_V + 3], th])

    def nees(self, x_true: np.ndarray) -> float:
        """Normalised estimation error squared of position, velocity and attitude (9 degrees of freedom)."""
        e = self.error_state(x_true)
        P = self.covariance[0:9, 0:9]
        return float(e @ np.linalg.solve(P, e))
