"""What each topic of the flight log is made of at a step: the writers of :class:`~controller.flightlog.logger.FlightLogger`.

A mixin of the logger (its state: the pilot, the estimator, the caches of the
step, the records' buffer): each ``_w_<topic>`` writes one due topic from the
step's true state ``xs`` (a list), the estimate ``est`` and what the pilot
and the estimator say, each fetched once per step (:meth:`TopicWriters._setpoint`;
:meth:`TopicWriters._estimate_health`, the estimator's ``health()``: validity,
accuracy, resets, fusion and fault flags; :meth:`TopicWriters._estimate_summary`,
the EKF's ``summary()``: the test ratios of every sample); the sensor
topics come with each new sample; a battery sample is logged
:data:`BATTERY_LAG_US` after its own time, at the first step then, so where
it lands in the file does not depend on when it arrived on its zenoh key.
"""

from __future__ import annotations

from controller.model import measurements as M

__all__ = ["TopicWriters", "BATTERY_LAG_US", "TRUTH_NAV", "control_mode_flags", "filter_fault_flags"]

BATTERY_LAG_US = 20_000  # us: a battery sample is logged at the first step this long after its time
_NEW_SAMPLE = M.NEW_GPS | M.NEW_BARO | M.NEW_MAG
#: What :meth:`TopicWriters._navigation` gives for the truth: (xy, z, v_xy, v_z valid), (eph, epv, evh, evv),
#: reset counters (xy, z, vxy, vz), the last resets' changes (x, y, z, vx, vy, vz), dead reckoning.
TRUTH_NAV = ((True, True, True, True), (0.0, 0.0, 0.0, 0.0), (0, 0, 0, 0), (0.0,) * 6, False)


def control_mode_flags(h, mag_fused: bool, armed: bool) -> int:
    """``estimator_status.control_mode_flags`` (PX4 v1.15's ``CS_*`` bits) of an ``EstimatorHealth``: tilt and
    yaw aligned (0, 1: the attitude is propagated), GNSS position (2), 3-axis magnetometer (5, fused within
    the last second), in air (7: armed and not landed by the land detector), barometer height (9), GNSS
    height (11), at rest (26), inertial dead reckoning (29), GNSS velocity (44)."""
    att = 3 if h.attitude_valid else 0
    return (att | (4 if h.cs_gnss_pos else 0) | (32 if mag_fused else 0)
            | (128 if armed and not h.cs_vehicle_at_rest else 0) | (512 if h.cs_baro_hgt else 0)
            | (2048 if h.cs_gps_hgt else 0) | ((1 << 26) if h.cs_vehicle_at_rest else 0)
            | ((1 << 29) if h.cs_inertial_dead_reckoning else 0) | ((1 << 44) if h.cs_gnss_vel else 0))


def filter_fault_flags(h) -> int:
    """``estimator_status.filter_fault_flags`` (PX4 v1.15's bits): bad vertical accelerometer (16), clipping (17)."""
    return (1 << 16 if h.fs_bad_acc_vertical else 0) | (1 << 17 if h.fs_bad_acc_clipping else 0)


class TopicWriters:
    """The topics' writers (module docstring); the logger holds the state they read."""

    # ------------------------------------------------------------------ the periodic topics
    def _setpoint(self, t_us: int) -> tuple:
        if self._sp_us != t_us:
            self._sp, self._sp_us = self.pilot.log_setpoint(), t_us
        return self._sp

    def _estimate_summary(self, t_us: int) -> dict | None:
        if self._summary is None:
            return None
        if self._summary_us != t_us:
            self._sum, self._summary_us = self._summary(), t_us
        return self._sum

    def _estimate_health(self, t_us: int):
        """The estimator's ``health()`` (:class:`controller.estimation.health.EstimatorHealth`) at this step,
        fetched once per step; None for an estimator without one."""
        if self._health is None:
            return None
        if self._health_us != t_us:
            h = self._health()
            self._h, self._health_us = h, t_us
            self._nav = ((h.xy_valid, h.z_valid, h.v_xy_valid, h.v_z_valid), (h.eph, h.epv, h.evh, h.evv),
                         (h.xy_reset_counter, h.z_reset_counter, h.vxy_reset_counter, h.vz_reset_counter),
                         (h.delta_xy[0], h.delta_xy[1], h.delta_z, h.delta_vxy[0], h.delta_vxy[1], h.delta_vz),
                         h.cs_inertial_dead_reckoning)
        return self._h

    def _navigation(self, t_us: int) -> tuple:
        """The estimate's validity, accuracy, resets and dead reckoning at this step (:data:`TRUTH_NAV`'s
        layout), PX4 EKF2's ``vehicle_local_position`` fields as the estimator's health has them; an
        estimator without one is valid and exact."""
        return TRUTH_NAV if self._estimate_health(t_us) is None else self._nav

    def _w_local_position(self, t_us, xs, est) -> None:
        self.records.put_local_position("vehicle_local_position", t_us, est.tolist(), self._navigation(t_us))

    def _w_global_position(self, t_us, xs, est) -> None:
        self.records.put_global_position("vehicle_global_position", t_us, est.tolist(), self._navigation(t_us))

    def _w_attitude(self, t_us, xs, est) -> None:
        self.records.put_attitude("vehicle_attitude", t_us, est[6:9].tolist())

    def _w_angular_velocity(self, t_us, xs, est) -> None:
        self.records.put_angular_velocity("vehicle_angular_velocity", t_us, est[9:12].tolist())

    def _w_local_position_truth(self, t_us, xs, est) -> None:
        self.records.put_local_position("vehicle_local_position_groundtruth", t_us, xs, TRUTH_NAV)

    def _w_global_position_truth(self, t_us, xs, est) -> None:
        self.records.put_global_position("vehicle_global_position_groundtruth", t_us, xs, TRUTH_NAV)

    def _w_attitude_truth(self, t_us, xs, est) -> None:
        self.records.put_attitude("vehicle_attitude_groundtruth", t_us, xs[6:9])

    def _w_angular_velocity_truth(self, t_us, xs, est) -> None:
        self.records.put_angular_velocity("vehicle_angular_velocity_groundtruth", t_us, xs[9:12])

    def _w_local_position_setpoint(self, t_us, xs, est) -> None:
        ref, sigma_d, _, _, _, thrust, _ = self._setpoint(t_us)
        if ref is not None:
            self.records.put_local_position_setpoint(t_us, ref, sigma_d, thrust)

    def _w_attitude_setpoint(self, t_us, xs, est) -> None:
        ref, sigma_d, _, _, _, thrust, _ = self._setpoint(t_us)
        if ref is not None:
            self.records.put_attitude_setpoint(t_us, sigma_d, ref[16], thrust)

    def _w_rates_setpoint(self, t_us, xs, est) -> None:
        ref, _, omega_d, _, _, thrust, _ = self._setpoint(t_us)
        if ref is not None:
            self.records.put_rates_setpoint(t_us, omega_d, thrust)

    def _w_thrust_torque(self, t_us, xs, est) -> None:
        sp = self._setpoint(t_us)
        if self._status is not None and self._status[1]:  # armed: the commands the actuators get
            self.records.put_thrust_torque_setpoints(t_us, sp[5], sp[6])

    def _w_motors(self, t_us, xs, est) -> None:
        self.records.put_actuator_motors(t_us, xs)

    def _w_estimator(self, t_us, xs, est) -> None:
        s = self._estimate_summary(t_us)
        if s is None:
            return
        h = self._estimate_health(t_us)
        if h is None:
            return
        armed = self._status is not None and self._status[1]
        self.records.put_estimator(t_us, s, h, control_mode_flags(h, s["since_mag"] < 1.0, armed),
                                   filter_fault_flags(h))

    def _w_disturbance(self, t_us, xs, est) -> None:
        sp = self._setpoint(t_us)
        if self._prev is None:
            self.records.put_disturbance(t_us, sp[3], sp[4], xs, xs, 0.0)
        else:
            self.records.put_disturbance(t_us, sp[3], sp[4], xs, self._prev.tolist(), (t_us - self._prev_us) * 1e-6)

    def _w_control_law(self, t_us, xs, est) -> None:
        self.records.put_control_law(t_us, self._variant)

    # ------------------------------------------------------------------ sensors and the battery
    def _sensors(self, t_us: int, meas) -> None:
        """sensor_combined every period with IMU samples; the GPS, barometer and magnetometer topics on a new
        sample (at their intervals)."""
        head = meas[:M.M_IMU + 2 * M.IMU_STRIDE].tolist()  # count, flags and (the default) two IMU rows
        n = int(head[M.M_N_IMU])
        if n:
            rows = head[M.M_IMU:] if n == 2 else meas[M.M_IMU:M.M_IMU + M.IMU_STRIDE * n].tolist()
            t_last = int(rows[-7] * 1e6 + 0.5)
            if t_last > self._imu_us:
                dt = t_last - self._imu_us if self._imu_us else int(n * 1e6 * (rows[-7] - rows[0]) / max(n - 1, 1))
                self.records.put_sensor_combined(t_last, rows, n, dt)
                self._imu_us = t_last
        flags = int(head[M.M_FLAGS])
        if flags & _NEW_SAMPLE:
            self._slow_sensors(t_us, meas, flags)

    def _slow_sensors(self, t_us: int, meas, flags: int) -> None:
        rec = self.records
        if flags & M.NEW_GPS and t_us >= self._gps_due:
            g = meas[M.M_GPS:M.M_GPS + M.GPS_SIZE].tolist()
            rec.put_gps(t_us, g, max(self.config.utc_start_us + int(g[M.G_T] * 1e6 + 0.5), 0))
            self._gps_due = t_us + self._intervals["vehicle_gps_position"]
        if flags & M.NEW_BARO and t_us >= self._baro_due:
            rec.put_air_data(t_us, meas[M.M_BARO:M.M_BARO + M.BARO_SIZE].tolist())
            self._baro_due = t_us + self._intervals["vehicle_air_data"]
        if flags & M.NEW_MAG and t_us >= self._mag_due:
            rec.put_magnetometer(t_us, meas[M.M_MAG:M.M_MAG + M.MAG_SIZE].tolist())
            self._mag_due = t_us + self._intervals["vehicle_magnetometer"]

    def battery(self, t: float, voltage_v: float, current_a: float, remaining: float, used_mah: float,
                cells: float) -> None:
        """A battery sample (any thread): logged at the first step :data:`BATTERY_LAG_US` after its time."""
        self._battery.append((int(t * 1e6 + 0.5), voltage_v, current_a, remaining, used_mah, cells))

    def _battery_step(self, t_us: int) -> None:
        q = self._battery
        while q and q[0][0] <= t_us - BATTERY_LAG_US:
            b = q.popleft()
            if b[0] >= self._battery_due and b[0] > self._t0_us - BATTERY_LAG_US:
                self.records.put_battery(*b, getattr(self, "_battery_warning", 0))
                self._battery_due = b[0] + self._intervals["battery_status"]

