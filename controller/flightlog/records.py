"""The flight log's records: one control step's state, estimate, setpoints and samples as PX4's fields.

:class:`Records` packs ``D`` messages of the topics of
:mod:`controller.flightlog.topics` into one pending buffer (a ``bytearray``,
one ``struct.pack_into`` per record, the message ids fixed by the topics'
order), which :class:`~controller.flightlog.logger.FlightLogger` hands to its
open files. Each ``put_<topic>`` method takes what the step gives and writes
the topic's fields in its format's order; what PX4 fills and this vehicle
cannot (accelerations it does not estimate, heading resets it never does,
sensor accuracies it is not told) is NaN or 0 as PX4 marks "unknown" or
"none", said at the field.

Frames and units are PX4's: NED and FRD as here (no conversion), metres,
radians, quaternions ``[w, x, y, z]`` of body FRD to NED (``mrp.quaternion_of``),
time in microseconds (``t_us``, the simulated time). Normalised setpoints:
thrust as PX4 normalises it (``MPC_THR_HOVER`` at the nominal hover, the
autopilot's ``thrust_norm``), torque over the airframe's largest torque
(``VehicleModel.torque_max``).
"""

from __future__ import annotations

import math

from controller.flightlog.topics import BY_NAME, PROJECT_TOPICS, TOPICS
from controller.flightlog.ulog import MSG, data_struct
from controller.math import mrp
from controller.model import atmosphere
from controller.model import measurements as M

__all__ = ["Records", "ORDER", "BUFFER_BYTES", "STEP_BYTES_MAX"]

NAN = math.nan
_axis = mrp.thrust_axis_ned.py_func  # the kernel's own formula, on Python floats (no numba call per record)
_quat = mrp.quaternion_of
_euler = mrp.euler_of
#: Every topic, in message-id order.
ORDER = tuple(t.name for t in TOPICS + PROJECT_TOPICS)
BUFFER_BYTES = 1 << 20  # the pending buffer
STEP_BYTES_MAX = 1 << 16  # more than one step ever packs (every topic, full rate, and the strings): flush before


def _wrap(a: float) -> float:
    """An angle in [-pi, pi] (PX4's yaw range)."""
    return math.remainder(a, math.tau)


class Records:
    """The pending buffer and the packers (module docstring).

    Parameters
    ----------
    home : controller.math.geodesy.Home
        The local frame's origin (``ref_lat``, ..., and every latitude and longitude).
    nominal : controller.model.vehicle.VehicleModel
        The controller's model: the true disturbances are computed through it,
        the torque is normalised by its ``torque_max``.
    """

    def __init__(self, home, nominal) -> None:
        self.home = home
        self.nominal = nominal
        self.buf = bytearray(BUFFER_BYTES)
        self.pos = 0
        self._packers = {}
        for mid, name in enumerate(ORDER):
            s = data_struct(BY_NAME[name].format)
            self._packers[name] = (s.pack_into, s.size - 3, mid)
        self._data = MSG["data"]
        self.ref_us = 0  # vehicle_local_position.ref_timestamp: when the frame's origin was set (the first step)
        self.thr_hover = 0.5  # MPC_THR_HOVER in force (the logger keeps it current)

    # ------------------------------------------------------------------ plumbing
    def room(self) -> bool:
        """Whether a whole step fits in what is left of the buffer."""
        return self.pos <= BUFFER_BYTES - STEP_BYTES_MAX

    def raw(self, message: bytes) -> None:
        """Append a whole message (a logged string, a parameter change)."""
        n = len(message)
        self.buf[self.pos:self.pos + n] = message
        self.pos += n

    def _put(self, name: str, *values) -> None:
        pack, size, mid = self._packers[name]
        pos = self.pos
        pack(self.buf, pos, size, 68, mid, *values)  # 68: 'D'
        self.pos = pos + size + 3

    # ------------------------------------------------------------------ commander
    def put_vehicle_status(self, t_us: int, armed_us: int, takeoff_us: int, armed: bool, nav: int, nav_us: int,
                           failsafe: bool, gcs_lost: bool, gcs_lost_count: int, mav_type: int) -> None:
        self._put("vehicle_status", t_us, armed_us, takeoff_us, 2 if armed else 1, 0, 0, nav_us, nav, nav,
                  0, 0, 1, failsafe, False, gcs_lost, gcs_lost_count & 0xFF, False, False, False, False,
                  mav_type & 0xFF, False, True, True)

    # ------------------------------------------------------------------ estimated and true state
    def put_local_position(self, name: str, t_us: int, s, nav: tuple) -> None:
        """``vehicle_local_position`` (or ``..._groundtruth``) of the state ``s`` (16 floats, as a list).

        ``nav``: the estimate's xy, z, v_xy, v_z validity; eph, epv, evh, evv (m, m/s, 1-sigma); the xy, z,
        vxy, vz reset counters; the last resets' changes (x, y, z, vx, vy, vz; m, m/s); dead reckoning
        (:data:`controller.flightlog.writers.TRUTH_NAV`'s layout). Accelerations: NaN (not estimated); the
        heading is good for control (the magnetometer or the truth); the distance to the ground: the height
        above home (flat ground), not valid (no range sensor); no speed or height limits (0).
        """
        yaw = _euler(s[6], s[7], s[8])[2]
        h = self.home
        valid, sd, rc, d, dr = nav
        self._put(name, t_us, t_us, valid[0], valid[1], valid[2], valid[3], s[0], s[1], s[2], d[0], d[1],
                  rc[0] & 0xFF, d[2], rc[1] & 0xFF, s[3], s[4], s[5], s[5], d[3], d[4], rc[2] & 0xFF, d[5],
                  rc[3] & 0xFF, NAN, NAN, NAN, yaw, 0.0, 0, True, True, True, self.ref_us, h.lat, h.lon, h.alt,
                  -s[2], False, 0, sd[0], sd[1], sd[2], sd[3], dr, 0.0, 0.0, 0.0, 0.0)

    def put_attitude(self, name: str, t_us: int, sigma) -> None:
        """``vehicle_attitude`` (or ``..._groundtruth``) of the MRP ``sigma`` (3 floats)."""
        q = _quat(sigma[0], sigma[1], sigma[2])
        self._put(name, t_us, t_us, q[0], q[1], q[2], q[3], 0.0, 0.0, 0.0, 0.0, 0)

    def put_angular_velocity(self, name: str, t_us: int, w) -> None:
        """``vehicle_angular_velocity`` (or ``..._groundtruth``); the derivative is NaN (not estimated)."""
        self._put(name, t_us, t_us, w[0], w[1], w[2], NAN, NAN, NAN)

    def put_global_position(self, name: str, t_us: int, s, nav: tuple) -> None:
        """``vehicle_global_position`` (or ``..._groundtruth``): the state's position as WGS-84 (no geoid:
        AMSL and ellipsoid altitudes are the same), ``nav`` as :meth:`put_local_position`'s (the altitude's
        reset is minus the down reset, as EKF2 gives it); the terrain is home's altitude."""
        h = self.home
        lat, lon, alt = h.to_geodetic(s[0], s[1], s[2])
        valid, sd, rc, d, dr = nav
        self._put(name, t_us, t_us, lat, lon, alt, alt, -d[2], rc[0] & 0xFF, rc[1] & 0xFF, sd[0], sd[1], h.alt,
                  True, dr)

    # ------------------------------------------------------------------ setpoints and commands
    def put_local_position_setpoint(self, t_us: int, ref: list, sigma_d: list, thrust_norm: float) -> None:
        """The reference flown (:mod:`controller.model.state` layout) and the thrust vector (NED, normalised)."""
        a = _axis(sigma_d[0], sigma_d[1], sigma_d[2])
        self._put("vehicle_local_position_setpoint", t_us, ref[0], ref[1], ref[2], _wrap(ref[15]), ref[16],
                  ref[3], ref[4], ref[5], ref[6], ref[7], ref[8], ref[9], ref[10], ref[11],
                  -thrust_norm * a[0], -thrust_norm * a[1], -thrust_norm * a[2])

    def put_attitude_setpoint(self, t_us: int, sigma_d: list, yaw_rate: float, thrust_norm: float) -> None:
        e = _euler(sigma_d[0], sigma_d[1], sigma_d[2])
        q = _quat(sigma_d[0], sigma_d[1], sigma_d[2])
        self._put("vehicle_attitude_setpoint", t_us, e[0], e[1], e[2], yaw_rate, q[0], q[1], q[2], q[3],
                  0.0, 0.0, -thrust_norm, False, False)

    def put_rates_setpoint(self, t_us: int, omega_d: list, thrust_norm: float) -> None:
        self._put("vehicle_rates_setpoint", t_us, omega_d[0], omega_d[1], omega_d[2], 0.0, 0.0, -thrust_norm, False)

    def put_thrust_torque_setpoints(self, t_us: int, thrust_norm: float, torque_norm: list) -> None:
        self._put("vehicle_thrust_setpoint", t_us, t_us, 0.0, 0.0, -thrust_norm)
        self._put("vehicle_torque_setpoint", t_us, t_us, torque_norm[0], torque_norm[1], torque_norm[2])

    def put_actuator_motors(self, t_us: int, x: list) -> None:
        """A notional quadrotor X of the actuators' actual thrust and torque (the plant has no motors).

        Motor ``i`` (PX4's quad X order: front right, rear left, front left, rear right; 1 and 2 turning
        counter-clockwise) is the thrust normalised as the thrust setpoint plus a quarter of the torque
        normalised as the torque setpoint, with PX4's signs, in [0, 1]; the other eight outputs NaN
        (none).
        """
        m = self.nominal
        thr = x[12] / m.hover_thrust * self.thr_hover
        r, p, y = x[13] / m.torque_max * 0.25, x[14] / m.torque_max * 0.25, x[15] / m.torque_max * 0.25
        mot = [thr - r + p + y, thr + r - p + y, thr + r + p - y, thr - r - p - y]
        mot = [min(max(v, 0.0), 1.0) for v in mot]
        self._put("actuator_motors", t_us, t_us, 0, *mot, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN)

    # ------------------------------------------------------------------ the pack
    def put_battery(self, t_us: int, voltage: float, current: float, remaining: float, used_mah: float,
                    cells: float, warning: int) -> None:
        """``battery_status`` of the simulated pack; no filter (the filtered values are the values), its
        scale, time remaining, temperature and capacity unknown (-1, NaN, 0)."""
        self._put("battery_status", t_us, True, voltage, voltage, current, current, current, used_mah, remaining,
                  -1.0, NAN, NAN, int(cells) & 0xFF, 0, 0, 0, 1, warning, 0)

    # ------------------------------------------------------------------ sensors
    def put_sensor_combined(self, t_us: int, rows: list, n: int, dt_us: int) -> None:
        """The period's IMU samples (``rows``: ``n`` rows of t, gyro, accel, flat) averaged, as PX4's sensors
        module averages over its integration period; at the last sample's time."""
        if n == 2:  # the default: a 1 kHz IMU, a 500 Hz control loop
            pack, size, mid = self._packers["sensor_combined"]
            pack(self.buf, self.pos, size, 68, mid, t_us, (rows[1] + rows[8]) * 0.5, (rows[2] + rows[9]) * 0.5,
                 (rows[3] + rows[10]) * 0.5, dt_us, 0, (rows[4] + rows[11]) * 0.5, (rows[5] + rows[12]) * 0.5,
                 (rows[6] + rows[13]) * 0.5, dt_us, 0, 0, 0, 0)
            self.pos += size + 3
            return
        g0 = g1 = g2 = a0 = a1 = a2 = 0.0
        for k in range(0, 7 * n, 7):
            g0 += rows[k + 1]
            g1 += rows[k + 2]
            g2 += rows[k + 3]
            a0 += rows[k + 4]
            a1 += rows[k + 5]
            a2 += rows[k + 6]
        f = 1.0 / n
        self._put("sensor_combined", t_us, g0 * f, g1 * f, g2 * f, dt_us, 0, a0 * f, a1 * f, a2 * f, dt_us,
                  0, 0, 0, 0)

    def put_gps(self, t_us: int, g: list, utc_us: int) -> None:
        """``vehicle_gps_position`` of a GPS sample (``g``: the block of :mod:`controller.model.measurements`),
        published when it arrives, ``timestamp_sample`` its time of validity; speed and course accuracies
        and the heading unknown (NaN); no jamming or spoofing detection (0)."""
        ts = max(int(g[M.G_T] * 1e6 + 0.5), 0)
        lat, lon, alt = self.home.to_geodetic(g[1], g[2], g[3])
        vn, ve, vd = g[4], g[5], g[6]
        self._put("vehicle_gps_position", t_us, ts, 0, lat, lon, alt, alt, NAN, NAN, int(g[M.G_FIX]), g[M.G_EPH],
                  g[M.G_EPV], g[M.G_HDOP], g[M.G_VDOP], 0, 0, 0, 0, 0, math.hypot(vn, ve), vn, ve, vd,
                  math.atan2(ve, vn), True, ts - t_us, utc_us, int(g[M.G_SATS]), NAN, NAN, NAN)

    def put_air_data(self, t_us: int, b: list) -> None:
        """``vehicle_air_data`` of a barometer sample: the pressure altitude and density of the standard
        atmosphere (:mod:`controller.model.atmosphere`)."""
        p = b[M.B_PRESSURE]
        alt = atmosphere.pressure_altitude(p) if p > 0.0 else NAN  # (the wire refuses a non-positive pressure)
        rho = atmosphere.density(alt) if p > 0.0 else NAN
        self._put("vehicle_air_data", t_us, max(int(b[M.B_T] * 1e6 + 0.5), 0), 0, alt, b[M.B_TEMPERATURE], p,
                  rho, 0)

    def put_magnetometer(self, t_us: int, m: list) -> None:
        self._put("vehicle_magnetometer", t_us, max(int(m[M.MG_T] * 1e6 + 0.5), 0), 0, m[1], m[2], m[3], 0)

    # ------------------------------------------------------------------ the estimator
    def put_estimator(self, t_us: int, s: dict, h, cs_flags: int, fault_flags: int) -> None:
        """``estimator_status`` and ``estimator_innovation_test_ratios`` of the EKF (its ``summary()`` ``s`` and
        its ``health()`` ``h``, an :class:`controller.estimation.health.EstimatorHealth`), as EKF2 fills them.

        ``estimator_status``: the accuracies are the health's eph and epv (EKF2's ``get_ekf_lpos_accuracy``),
        the test ratios its reported ones (``|innovation| / (gate sqrt(S))``, NaN for a source not in use;
        heading: the magnetometer's), ``cs_flags`` and ``fault_flags`` the ``control_mode_flags`` and
        ``filter_fault_flags`` bits, the solution status from the validity flags (GPS glitch: the latest
        GNSS velocity or position rejected; bad accelerometer: its vertical check), the reset counts the
        health's. No output predictor (its tracking error 0) and no time slip in lockstep (0); the GNSS
        checks' bits, the preflight innovation checks and the legacy (LPE) health and timeout flags 0.
        ``estimator_innovation_test_ratios``: EKF2's aid-source ratios, ``innovation^2 / (gate^2 S)``, of the
        latest sample whether fused or not (the summary's squared): each axis of the GNSS velocity, the GNSS
        horizontal position and the magnetometer has the largest axis's; sensors this vehicle has not
        (vision, range, flow, airspeed, sideslip, drag) and the heading (the 3-axis field is fused) NaN.
        """
        sol = ((1 if h.attitude_valid else 0) | (2 if h.v_xy_valid else 0) | (4 if h.v_z_valid else 0)
               | (24 if h.xy_valid else 0) | (32 if h.z_valid else 0) | (768 if h.cs_gnss_pos else 0)
               | (1024 if h.reject_hor_pos or h.reject_hor_vel else 0) | (2048 if h.fs_bad_acc_vertical else 0))
        self._put("estimator_status", t_us, t_us, 0.0, 0.0, 0.0, 0, cs_flags, fault_flags, h.eph, h.epv,
                  h.mag_test_ratio, h.vel_test_ratio, h.pos_test_ratio, h.hgt_test_ratio, NAN, NAN, NAN, sol,
                  h.vxy_reset_counter & 0xFF, h.vz_reset_counter & 0xFF, h.xy_reset_counter & 0xFF,
                  h.z_reset_counter & 0xFF, 0, 0.0, False, False, False, False, False, 0, 0, 0, 0, 0, 0)
        v, ph, pv, hg, mg = (s["vel_ratio"] ** 2, s["pos_horiz_ratio"] ** 2, s["pos_vert_ratio"] ** 2,
                             s["hgt_ratio"] ** 2, s["mag_ratio"] ** 2)
        self._put("estimator_innovation_test_ratios", t_us, t_us, v, v, v, ph, ph, pv, NAN, NAN, NAN, NAN, NAN,
                  NAN, NAN, hg, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, mg, mg, mg, NAN, NAN, NAN, NAN, NAN, NAN)

    # ------------------------------------------------------------------ this project's
    def put_disturbance(self, t_us: int, eso_acc: list, eso_rot: list, x: list, x_prev: list, dt: float) -> None:
        """``vtol_disturbance``: the ESO's estimates beside the true compound disturbances over the last period
        (:mod:`controller.flightlog.topics`)."""
        m = self.nominal
        if dt > 0.0:
            a = _axis(x_prev[6], x_prev[7], x_prev[8])
            k = x_prev[12] / m.mass
            acc = [(x[3] - x_prev[3]) / dt + a[0] * k, (x[4] - x_prev[4]) / dt + a[1] * k,
                   (x[5] - x_prev[5]) / dt - m.gravity + a[2] * k]
            j = m.inertia_diag
            w = x_prev[9:12]
            jw = (j[0] * w[0], j[1] * w[1], j[2] * w[2])
            gyro = (w[1] * jw[2] - w[2] * jw[1], w[2] * jw[0] - w[0] * jw[2], w[0] * jw[1] - w[1] * jw[0])
            rot = [(x[9 + i] - w[i]) / dt - (x_prev[13 + i] - gyro[i]) / j[i] for i in range(3)]
        else:
            acc = rot = [NAN] * 3
        self._put("vtol_disturbance", t_us, eso_acc[0], eso_acc[1], eso_acc[2], acc[0], acc[1], acc[2],
                  eso_rot[0], eso_rot[1], eso_rot[2], rot[0], rot[1], rot[2])

    def put_control_law(self, t_us: int, variant: int) -> None:
        m = self.nominal
        self._put("vtol_control_law", t_us, variant, m.hover_thrust, self.thr_hover, m.torque_max)
