"""The topics of the flight log: PX4 v1.15's uORB messages as PX4 names them, and this project's own.

Each :class:`Topic` is a name, its :class:`~controller.flightlog.ulog.Format`
(the fields of PX4's ``msg/*.msg`` of v1.15 that this vehicle can fill, in
the message's order, with PX4's names, types and units; fields it cannot
fill are left out rather than made up) and the interval PX4's logger logs it
at (``src/modules/logger/logged_topics.cpp``, the default profile; the
ground truth at the intervals of its SITL block). Interval 0 is every
publication: each control period, or each new sensor sample.

Topics PX4 has no message for start with ``vtol_`` (:data:`PROJECT_TOPICS`):

``vtol_disturbance``
    The ESO's estimates of the compound disturbances (``eso_accel_ned``,
    m/s^2, NED, the translational ESO's ``z2``; ``eso_rot_body``, rad/s^2,
    body, the rotational one mapped to an angular acceleration) beside the
    true ones, computed from the simulator's true state through the
    controller's nominal model: ``true_accel_ned = dv/dt - g e3 + R e3 T / m0``
    and ``true_rot_body = dw/dt - J0^-1 (tau - w x J0 w)``, ``dv/dt`` and
    ``dw/dt`` the true state's change over the control period that ended at
    the sample, ``T``, ``tau`` the actuators' actual thrust and torque then.
``vtol_control_law``
    The law flown (``variant``: 0 the paper's as printed, 1 repaired, 255 a
    law without variants; its name is the info key ``vtol_law``) and the
    constants that turn the normalised setpoints back into SI units:
    ``hover_thrust_n`` (the nominal hover, N) with ``mpc_thr_hover`` (the
    thrust setpoint there) and ``torque_max_nm`` (the torque setpoint's 1).
"""

from __future__ import annotations

from dataclasses import dataclass

from controller.flightlog.ulog import Field, Format

__all__ = ["Topic", "TOPICS", "PROJECT_TOPICS", "BY_NAME"]


def _f(spec: str) -> tuple[Field, ...]:
    """Fields from ``"type name; type[n] name; ..."``."""
    out = []
    for part in spec.split(";"):
        part = part.strip()
        if not part:
            continue
        t, name = part.split()
        n = 0
        if "[" in t:
            t, n = t[:-1].split("[")
            n = int(n)
        out.append(Field(t, name, n))
    return tuple(out)


@dataclass(frozen=True)
class Topic:
    """A logged topic: its name (the format's), its fields and PX4's logging interval (ms; 0: every sample)."""

    name: str
    fields: tuple[Field, ...]
    interval_ms: int

    @property
    def format(self) -> Format:
        return Format(self.name, self.fields)


_LOCAL_POSITION = _f("""
    uint64_t timestamp; uint64_t timestamp_sample; bool xy_valid; bool z_valid; bool v_xy_valid; bool v_z_valid;
    float x; float y; float z; float[2] delta_xy; uint8_t xy_reset_counter; float delta_z; uint8_t z_reset_counter;
    float vx; float vy; float vz; float z_deriv; float[2] delta_vxy; uint8_t vxy_reset_counter; float delta_vz;
    uint8_t vz_reset_counter; float ax; float ay; float az; float heading; float delta_heading;
    uint8_t heading_reset_counter; bool heading_good_for_control; bool xy_global; bool z_global;
    uint64_t ref_timestamp; double ref_lat; double ref_lon; float ref_alt; float dist_bottom; bool dist_bottom_valid;
    uint8_t dist_bottom_sensor_bitfield; float eph; float epv; float evh; float evv; bool dead_reckoning;
    float vxy_max; float vz_max; float hagl_min; float hagl_max""")
_ATTITUDE = _f("uint64_t timestamp; uint64_t timestamp_sample; float[4] q; float[4] delta_q_reset; "
               "uint8_t quat_reset_counter")
_ANGULAR_VELOCITY = _f("uint64_t timestamp; uint64_t timestamp_sample; float[3] xyz; float[3] xyz_derivative")
_GLOBAL_POSITION = _f("""
    uint64_t timestamp; uint64_t timestamp_sample; double lat; double lon; float alt; float alt_ellipsoid;
    float delta_alt; uint8_t lat_lon_reset_counter; uint8_t alt_reset_counter; float eph; float epv;
    float terrain_alt; bool terrain_alt_valid; bool dead_reckoning""")
_SETPOINT_3 = _f("uint64_t timestamp; uint64_t timestamp_sample; float[3] xyz")

#: PX4's topics, in the order their messages are subscribed (message id = index).
TOPICS: tuple[Topic, ...] = (
    Topic("vehicle_status", _f("""
        uint64_t timestamp; uint64_t armed_time; uint64_t takeoff_time; uint8_t arming_state;
        uint8_t latest_arming_reason; uint8_t latest_disarming_reason; uint64_t nav_state_timestamp;
        uint8_t nav_state_user_intention; uint8_t nav_state; uint8_t executor_in_charge; uint8_t hil_state;
        uint8_t vehicle_type; bool failsafe; bool failsafe_and_user_took_over; bool gcs_connection_lost;
        uint8_t gcs_connection_lost_counter; bool is_vtol; bool is_vtol_tailsitter; bool in_transition_mode;
        bool in_transition_to_fw; uint8_t system_type; bool safety_button_available; bool safety_off;
        bool pre_flight_checks_pass"""), 0),
    Topic("vehicle_local_position", _LOCAL_POSITION, 100),
    Topic("vehicle_local_position_setpoint", _f("""
        uint64_t timestamp; float x; float y; float z; float yaw; float yawspeed; float vx; float vy; float vz;
        float[3] acceleration; float[3] jerk; float[3] thrust"""), 100),
    Topic("vehicle_attitude", _ATTITUDE, 50),
    Topic("vehicle_attitude_setpoint", _f("""
        uint64_t timestamp; float roll_body; float pitch_body; float yaw_body; float yaw_sp_move_rate; float[4] q_d;
        float[3] thrust_body; bool reset_integral; bool fw_control_yaw_wheel"""), 50),
    Topic("vehicle_angular_velocity", _ANGULAR_VELOCITY, 20),
    Topic("vehicle_rates_setpoint", _f("""
        uint64_t timestamp; float roll; float pitch; float yaw; float[3] thrust_body; bool reset_integral"""), 20),
    Topic("vehicle_thrust_setpoint", _SETPOINT_3, 20),
    Topic("vehicle_torque_setpoint", _SETPOINT_3, 20),
    Topic("actuator_motors", _f("uint64_t timestamp; uint64_t timestamp_sample; uint16_t reversible_flags; "
                                "float[12] control"), 100),
    Topic("battery_status", _f("""
        uint64_t timestamp; bool connected; float voltage_v; float voltage_filtered_v; float current_a;
        float current_filtered_a; float current_average_a; float discharged_mah; float remaining; float scale;
        float time_remaining_s; float temperature; uint8_t cell_count; uint8_t source; uint8_t priority;
        uint16_t capacity; uint8_t id; uint8_t warning; uint8_t mode"""), 200),
    Topic("vehicle_global_position", _GLOBAL_POSITION, 200),
    Topic("vehicle_gps_position", _f("""
        uint64_t timestamp; uint64_t timestamp_sample; uint32_t device_id; double latitude_deg; double longitude_deg;
        double altitude_msl_m; double altitude_ellipsoid_m; float s_variance_m_s; float c_variance_rad;
        uint8_t fix_type; float eph; float epv; float hdop; float vdop; int32_t noise_per_ms;
        uint16_t automatic_gain_control; uint8_t jamming_state; int32_t jamming_indicator; uint8_t spoofing_state;
        float vel_m_s; float vel_n_m_s; float vel_e_m_s; float vel_d_m_s; float cog_rad; bool vel_ned_valid;
        int32_t timestamp_time_relative; uint64_t time_utc_usec; uint8_t satellites_used; float heading;
        float heading_offset; float heading_accuracy"""), 100),
    Topic("sensor_combined", _f("""
        uint64_t timestamp; float[3] gyro_rad; uint32_t gyro_integral_dt; int32_t accelerometer_timestamp_relative;
        float[3] accelerometer_m_s2; uint32_t accelerometer_integral_dt; uint8_t accelerometer_clipping;
        uint8_t gyro_clipping; uint8_t accel_calibration_count; uint8_t gyro_calibration_count"""), 0),
    Topic("vehicle_air_data", _f("""
        uint64_t timestamp; uint64_t timestamp_sample; uint32_t baro_device_id; float baro_alt_meter;
        float baro_temp_celcius; float baro_pressure_pa; float rho; uint8_t calibration_count"""), 200),
    Topic("vehicle_magnetometer", _f("""
        uint64_t timestamp; uint64_t timestamp_sample; uint32_t device_id; float[3] magnetometer_ga;
        uint8_t calibration_count"""), 200),
    Topic("estimator_status", _f("""
        uint64_t timestamp; uint64_t timestamp_sample; float[3] output_tracking_error; uint16_t gps_check_fail_flags;
        uint64_t control_mode_flags; uint32_t filter_fault_flags; float pos_horiz_accuracy; float pos_vert_accuracy;
        float hdg_test_ratio; float vel_test_ratio; float pos_test_ratio; float hgt_test_ratio; float tas_test_ratio;
        float hagl_test_ratio; float beta_test_ratio; uint16_t solution_status_flags; uint8_t reset_count_vel_ne;
        uint8_t reset_count_vel_d; uint8_t reset_count_pos_ne; uint8_t reset_count_pod_d; uint8_t reset_count_quat;
        float time_slip; bool pre_flt_fail_innov_heading; bool pre_flt_fail_innov_vel_horiz;
        bool pre_flt_fail_innov_vel_vert; bool pre_flt_fail_innov_height; bool pre_flt_fail_mag_field_disturbed;
        uint32_t accel_device_id; uint32_t gyro_device_id; uint32_t baro_device_id; uint32_t mag_device_id;
        uint8_t health_flags; uint8_t timeout_flags"""), 200),
    Topic("estimator_innovation_test_ratios", _f("""
        uint64_t timestamp; uint64_t timestamp_sample; float[2] gps_hvel; float gps_vvel; float[2] gps_hpos;
        float gps_vpos; float[2] ev_hvel; float ev_vvel; float[2] ev_hpos; float ev_vpos; float rng_vpos;
        float baro_vpos; float[2] aux_hvel; float aux_vvel; float[2] flow; float[2] terr_flow; float heading;
        float[3] mag_field; float[2] drag; float airspeed; float beta; float hagl; float hagl_rate"""), 500),
    Topic("vehicle_local_position_groundtruth", _LOCAL_POSITION, 20),
    Topic("vehicle_attitude_groundtruth", _ATTITUDE, 10),
    Topic("vehicle_angular_velocity_groundtruth", _ANGULAR_VELOCITY, 10),
    Topic("vehicle_global_position_groundtruth", _GLOBAL_POSITION, 100),
)

#: This project's topics (module docstring).
PROJECT_TOPICS: tuple[Topic, ...] = (
    Topic("vtol_disturbance", _f("""
        uint64_t timestamp; float[3] eso_accel_ned; float[3] true_accel_ned; float[3] eso_rot_body;
        float[3] true_rot_body"""), 20),
    Topic("vtol_control_law", _f("""
        uint64_t timestamp; uint8_t variant; float hover_thrust_n; float mpc_thr_hover; float torque_max_nm"""), 1000),
)

BY_NAME = {t.name: t for t in TOPICS + PROJECT_TOPICS}
