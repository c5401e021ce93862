"""The telemetry messages, one builder per stream, and each stream's default rate and MAV_DATA_STREAM group.

Messages: HEARTBEAT, SYS_STATUS (with the simulated battery and the
geofence bits), BATTERY_STATUS, ATTITUDE, ATTITUDE_QUATERNION,
LOCAL_POSITION_NED, GLOBAL_POSITION_INT, GPS_RAW_INT, HOME_POSITION,
GPS_GLOBAL_ORIGIN, VFR_HUD, EXTENDED_SYS_STATE, POSITION_TARGET_LOCAL_NED and
POSITION_TARGET_GLOBAL_INT (the reference the controller tracks: in OFFBOARD
the shaped setpoint), ATTITUDE_TARGET (the desired attitude, rate and thrust
of the last step), ORBIT_EXECUTION_STATUS (while orbiting), MISSION_CURRENT,
and the controller's ESO disturbance estimates as DEBUG_VECT ``ESO_ACC``
(translational, m/s^2, NED) and ``ESO_ROT`` (rotational, rad/s^2, body). Each
is built from the vehicle as last heard (:class:`link.vehicle.VehicleView`);
timestamps inside are simulated time. When they are sent is
:mod:`link.streams.scheduler`'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink

from controller.model.enums import Mode, StatusFlag
from controller.model.state import REF_ACC, REF_POS, REF_VEL, REF_YAW, REF_YAW_RATE
from link import attitude, modes
from link.context import LinkContext
from link.streams.sensors import SENSOR_STREAMS, SensorMessages

__all__ = ["StreamSpec", "STREAMS", "BY_ID", "StreamMessages"]

M = mavlink
_SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | M.MAV_SYS_STATUS_SENSOR_GPS | M.MAV_SYS_STATUS_AHRS
)
_CONTROL = (
    M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | M.MAV_SYS_STATUS_SENSOR_YAW_POSITION | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
)
_FENCE = M.MAV_SYS_STATUS_GEOFENCE
_BATTERY = M.MAV_SYS_STATUS_SENSOR_BATTERY
_PREARM = M.MAV_SYS_STATUS_PREARM_CHECK


@dataclass(frozen=True)
class StreamSpec:
    """A stream: its message id, default rate and MAV_DATA_STREAM group."""

    msg_id: int
    default_hz: float
    group: int | None  # MAV_DATA_STREAM_* it belongs to (None: only SET_MESSAGE_INTERVAL)


STREAMS: dict[str, StreamSpec] = {
    "HEARTBEAT": StreamSpec(M.MAVLINK_MSG_ID_HEARTBEAT, 1.0, None),
    "SYS_STATUS": StreamSpec(M.MAVLINK_MSG_ID_SYS_STATUS, 1.0, M.MAV_DATA_STREAM_EXTENDED_STATUS),
    "GPS_RAW_INT": StreamSpec(M.MAVLINK_MSG_ID_GPS_RAW_INT, 5.0, M.MAV_DATA_STREAM_EXTENDED_STATUS),
    "MISSION_CURRENT": StreamSpec(M.MAVLINK_MSG_ID_MISSION_CURRENT, 1.0, M.MAV_DATA_STREAM_EXTENDED_STATUS),
    "EXTENDED_SYS_STATE": StreamSpec(M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 1.0, M.MAV_DATA_STREAM_EXTENDED_STATUS),
    "ATTITUDE": StreamSpec(M.MAVLINK_MSG_ID_ATTITUDE, 10.0, M.MAV_DATA_STREAM_EXTRA1),
    "ATTITUDE_QUATERNION": StreamSpec(M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, 10.0, M.MAV_DATA_STREAM_EXTRA1),
    "LOCAL_POSITION_NED": StreamSpec(M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 10.0, M.MAV_DATA_STREAM_POSITION),
    "GLOBAL_POSITION_INT": StreamSpec(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 10.0, M.MAV_DATA_STREAM_POSITION),
    "VFR_HUD": StreamSpec(M.MAVLINK_MSG_ID_VFR_HUD, 4.0, M.MAV_DATA_STREAM_EXTRA2),
    "POSITION_TARGET_LOCAL_NED": StreamSpec(
        M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, 10.0, M.MAV_DATA_STREAM_RAW_CONTROLLER
    ),
    "DEBUG_VECT": StreamSpec(M.MAVLINK_MSG_ID_DEBUG_VECT, 10.0, M.MAV_DATA_STREAM_RAW_CONTROLLER),
    "POSITION_TARGET_GLOBAL_INT": StreamSpec(
        M.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT, 4.0, M.MAV_DATA_STREAM_RAW_CONTROLLER
    ),
    "ATTITUDE_TARGET": StreamSpec(M.MAVLINK_MSG_ID_ATTITUDE_TARGET, 10.0, M.MAV_DATA_STREAM_RAW_CONTROLLER),
    "BATTERY_STATUS": StreamSpec(M.MAVLINK_MSG_ID_BATTERY_STATUS, 1.0, M.MAV_DATA_STREAM_EXTENDED_STATUS),
    "ORBIT_EXECUTION_STATUS": StreamSpec(M.MAVLINK_MSG_ID_ORBIT_EXECUTION_STATUS, 2.0, None),
    "HOME_POSITION": StreamSpec(M.MAVLINK_MSG_ID_HOME_POSITION, 0.5, None),
    "GPS_GLOBAL_ORIGIN": StreamSpec(M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, 0.2, None),
}
STREAMS.update({name: StreamSpec(*spec) for name, spec in SENSOR_STREAMS.items()})  # link.streams.sensors
#: Message id -> stream name.
BY_ID = {spec.msg_id: name for name, spec in STREAMS.items()}


def _clamp_int(v: float, lo: int, hi: int) -> int:
    if not math.isfinite(v):
        return lo
    return int(min(max(round(v), lo), hi))


class StreamMessages:
    """The builders: ``builder(name)()`` is the list of messages stream ``name`` sends now (may be empty).

    Parameters
    ----------
    ctx : LinkContext
    mission_current : callable
        ``() -> (seq, total, MISSION_STATE)`` for MISSION_CURRENT (the mission protocol's).
    link_errors : callable
        ``() -> int``, frames the adapter could not decode (SYS_STATUS ``errors_comm``).
    """

    def __init__(self, ctx: LinkContext, *, mission_current: Callable[[], tuple[int, int, int]],
                 link_errors: Callable[[], int]) -> None:
        self.mav = ctx.mav
        self.cfg = ctx.cfg
        self.view = ctx.view
        self._mission_current = mission_current
        self._link_errors = link_errors
        self._builders: dict[str, Callable[[], list]] = {
            "HEARTBEAT": self.heartbeat,
            "SYS_STATUS": self.sys_status,
            "GPS_RAW_INT": self.gps_raw_int,
            "MISSION_CURRENT": self.mission_current,
            "EXTENDED_SYS_STATE": self.extended_sys_state,
            "ATTITUDE": self.attitude,
            "ATTITUDE_QUATERNION": self.attitude_quaternion,
            "LOCAL_POSITION_NED": self.local_position_ned,
            "GLOBAL_POSITION_INT": self.global_position_int,
            "VFR_HUD": self.vfr_hud,
            "POSITION_TARGET_LOCAL_NED": self.position_target_local_ned,
            "POSITION_TARGET_GLOBAL_INT": self.position_target_global_int,
            "ATTITUDE_TARGET": self.attitude_target,
            "BATTERY_STATUS": self.battery_status,
            "ORBIT_EXECUTION_STATUS": self.orbit_execution_status,
            "DEBUG_VECT": self.debug_vect,
            "HOME_POSITION": self.home_position,
            "GPS_GLOBAL_ORIGIN": self.gps_global_origin,
        }
        self.sensors = SensorMessages(ctx)
        self._builders.update(self.sensors.builders)

    def builder(self, name: str) -> Callable[[], list]:
        """The builder of stream ``name`` (one of :data:`STREAMS`)."""
        return self._builders[name]

    def system_status(self) -> int:
        v = self.view
        if (v.controller_seen and not v.controller_alive) or (v.sim_seen and not v.sim_alive):
            return M.MAV_STATE_CRITICAL
        if not (v.controller_alive and v.sim_alive):
            return M.MAV_STATE_BOOT if not (v.controller_seen or v.sim_seen) else M.MAV_STATE_CRITICAL
        if v.armed and v.status is not None and v.status.flags & StatusFlag.FAILSAFE:
            return M.MAV_STATE_CRITICAL  # PX4's HEARTBEAT while a failsafe action is flown
        return M.MAV_STATE_ACTIVE if v.armed else M.MAV_STATE_STANDBY

    def heartbeat(self) -> list:
        v = self.view
        return [
            self.mav.heartbeat_encode(
                M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, modes.base_mode(v.mode, v.armed),
                modes.custom_mode(v.mode), self.system_status(),
            )
        ]

    def sys_status(self) -> list:
        """Sensors, controllers, prearm; the battery (voltage, current, charge) and the geofence as PX4 reports them:
        GEOFENCE present always, enabled while a fence or distance limit is in force, healthy unless breached."""
        v = self.view
        st = v.status
        flags = st.flags if st is not None else StatusFlag(0)
        present = _SENSORS | _CONTROL | _FENCE | _PREARM | _BATTERY
        health = 0 if flags & StatusFlag.FENCE_BREACHED else _FENCE
        simulated = self.sensors.sensor_bits()  # the simulated sensors, when the simulator has them
        if simulated is not None:
            present = simulated[0] | _CONTROL | _FENCE | _PREARM | _BATTERY
            health |= simulated[1]
        elif v.sim_alive and v.state_fresh():
            health |= _SENSORS
        enabled = present & ~_FENCE | (_FENCE if flags & StatusFlag.FENCE_ENABLED else 0)
        if v.controller_alive:
            health |= _CONTROL
        if v.sim_alive and v.controller_alive:
            health |= _PREARM
        b = v.battery
        if b is not None and not flags & StatusFlag.BATTERY_CRITICAL:
            health |= _BATTERY
        volt, amp, pct = (_clamp_int(b.voltage_v * 1000, 0, 0xFFFE), _clamp_int(b.current_a * 100, 0, 32767),
                          _clamp_int(b.remaining * 100, 0, 100)) if b is not None else (0xFFFF, -1, -1)
        return [
            self.mav.sys_status_encode(
                present, enabled, health, 0, volt, amp, pct, 0,
                min(self._link_errors(), 0xFFFF), 0, 0, 0, 0,
            )
        ]

    def battery_status(self) -> list:
        """The simulated pack: per-cell voltages (the pack's, evenly), current, charge used, state (PX4's levels)."""
        v = self.view
        b = v.battery
        if b is None:
            return []
        cells = max(1, int(round(b.cells)))
        mv = _clamp_int(b.voltage_v * 1000.0 / cells, 0, 0xFFFE)
        voltages = [mv] * min(cells, 10) + [0xFFFF] * (10 - min(cells, 10))
        ext = [mv] * max(0, min(cells - 10, 4)) + [0] * (4 - max(0, min(cells - 10, 4)))
        flags = v.status.flags if v.status is not None else StatusFlag(0)
        state = (M.MAV_BATTERY_CHARGE_STATE_CRITICAL if flags & StatusFlag.BATTERY_CRITICAL
                 else M.MAV_BATTERY_CHARGE_STATE_LOW if flags & StatusFlag.BATTERY_LOW else M.MAV_BATTERY_CHARGE_STATE_OK)
        return [self.mav.battery_status_encode(
            0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO, 0x7FFF, voltages,
            _clamp_int(b.current_a * 100, -1, 32767), _clamp_int(b.used_mah, -1, 2**31 - 1), -1,
            _clamp_int(b.remaining * 100, 0, 100), 0, state, ext, 0, 0)]

    def gps_raw_int(self) -> list:
        v = self.view
        receiver = self.sensors.gps_raw_int()  # the simulated receiver, when there is one
        if receiver is not None:
            return receiver
        if v.state is None:
            return [self.mav.gps_raw_int_encode(v.time_usec(), M.GPS_FIX_TYPE_NO_FIX, 0, 0, 0,
                                                0xFFFF, 0xFFFF, 0xFFFF, 0xFFFF, 0)]
        lat, lon, alt = v.geodetic()
        vel = v.vel_ned()
        gs = math.hypot(vel[0], vel[1])
        cog = math.degrees(math.atan2(vel[1], vel[0])) % 360.0 if gs > 0.2 else 0.0
        fix = M.GPS_FIX_TYPE_3D_FIX if v.state_fresh() else M.GPS_FIX_TYPE_NO_FIX
        return [
            self.mav.gps_raw_int_encode(
                v.time_usec(), fix, _clamp_int(lat * 1e7, -900000000, 900000000),
                _clamp_int(lon * 1e7, -1800000000, 1800000000), _clamp_int(alt * 1000, -2**31, 2**31 - 1),
                80, 120, _clamp_int(gs * 100, 0, 0xFFFE), _clamp_int(cog * 100, 0, 35999), 14,
            )
        ]

    def mission_current(self) -> list:
        seq, total, state = self._mission_current()
        return [self.mav.mission_current_encode(seq, total, state, 0)]

    def extended_sys_state(self) -> list:
        """PX4's landed state: ON_GROUND as its land detector says (the controller's status), not at the
        first ground contact (a landing's touchdown is confirmed LNDMC_TRIG_TIME later, as PX4)."""
        v = self.view
        if v.state is None:
            landed = M.MAV_LANDED_STATE_UNDEFINED
        elif v.on_ground if v.status is None else bool(v.status.flags & StatusFlag.LANDED):
            landed = M.MAV_LANDED_STATE_ON_GROUND
        elif v.mode == Mode.TAKEOFF:
            landed = M.MAV_LANDED_STATE_TAKEOFF
        elif v.mode == Mode.LAND:
            landed = M.MAV_LANDED_STATE_LANDING
        else:
            landed = M.MAV_LANDED_STATE_IN_AIR
        return [self.mav.extended_sys_state_encode(M.MAV_VTOL_STATE_UNDEFINED, landed)]

    def attitude(self) -> list:
        v = self.view
        if v.state is None:
            return []
        r, p, y = (float(a) for a in v.euler())
        w = v.omega_body()
        return [self.mav.attitude_encode(v.nav_time_boot_ms(), r, p, y, float(w[0]), float(w[1]), float(w[2]))]

    def attitude_quaternion(self) -> list:
        v = self.view
        if v.state is None:
            return []
        q = v.quaternion()
        w = v.omega_body()
        return [self.mav.attitude_quaternion_encode(
            v.nav_time_boot_ms(), q[0], q[1], q[2], q[3], float(w[0]), float(w[1]), float(w[2]))]

    def local_position_ned(self) -> list:
        v = self.view
        if v.state is None:
            return []
        p, vel = v.pos_ned(), v.vel_ned()
        return [self.mav.local_position_ned_encode(v.nav_time_boot_ms(), *(float(a) for a in p),
                                                   *(float(a) for a in vel))]

    def global_position_int(self) -> list:
        v = self.view
        if v.state is None:
            return []
        lat, lon, alt = v.geodetic()
        vel = v.vel_ned()
        rel = -float(v.pos_ned()[2])
        return [
            self.mav.global_position_int_encode(
                v.nav_time_boot_ms(), _clamp_int(lat * 1e7, -900000000, 900000000),
                _clamp_int(lon * 1e7, -1800000000, 1800000000), _clamp_int(alt * 1000, -2**31, 2**31 - 1),
                _clamp_int(rel * 1000, -2**31, 2**31 - 1), _clamp_int(vel[0] * 100, -32768, 32767),
                _clamp_int(vel[1] * 100, -32768, 32767), _clamp_int(vel[2] * 100, -32768, 32767),
                _clamp_int(v.heading_deg() * 100, 0, 35999),
            )
        ]

    def vfr_hud(self) -> list:
        v = self.view
        if v.state is None:
            return []
        vel = v.vel_ned()
        gs = math.hypot(vel[0], vel[1])
        _, _, alt = v.geodetic()
        throttle = _clamp_int(100.0 * v.thrust_n() / self.cfg.thrust_max, 0, 100)
        return [self.mav.vfr_hud_encode(gs, gs, _clamp_int(v.heading_deg(), 0, 359), throttle, alt,
                                        -float(vel[2]))]

    def position_target_local_ned(self) -> list:
        v = self.view
        if v.status is None:
            return []
        ref = v.status.reference
        p, vel, acc = ref[REF_POS], ref[REF_VEL], ref[REF_ACC]
        return [
            self.mav.position_target_local_ned_encode(
                int(min(max(v.status.t, 0.0) * 1000, 2**32 - 1)), M.MAV_FRAME_LOCAL_NED, 0,
                *(float(a) for a in p), *(float(a) for a in vel), *(float(a) for a in acc),
                float(ref[REF_YAW]), float(ref[REF_YAW_RATE]),
            )
        ]

    def position_target_global_int(self) -> list:
        v = self.view
        if v.status is None:
            return []
        ref = v.status.reference
        lat, lon, alt = self.cfg.home.to_geodetic(*(float(a) for a in ref[REF_POS]))
        vel, acc = ref[REF_VEL], ref[REF_ACC]
        return [
            self.mav.position_target_global_int_encode(
                int(min(max(v.status.t, 0.0) * 1000, 2**32 - 1)), M.MAV_FRAME_GLOBAL_INT, 0,
                _clamp_int(lat * 1e7, -900000000, 900000000), _clamp_int(lon * 1e7, -1800000000, 1800000000),
                float(alt), *(float(a) for a in vel), *(float(a) for a in acc),
                float(ref[REF_YAW]), float(ref[REF_YAW_RATE]),
            )
        ]

    def attitude_target(self) -> list:
        """The desired attitude (body FRD -> NED), body rate and collective thrust (normalised as PX4's, 0..1)."""
        v = self.view
        if v.status is None:
            return []
        st = v.status
        q = [float(a) for a in attitude.quaternion(st.sigma_d)]
        w = st.omega_d_body
        thrust = float(st.thrust_norm)
        return [self.mav.attitude_target_encode(int(min(max(st.t, 0.0) * 1000, 2**32 - 1)), 0, q,
                                                float(w[0]), float(w[1]), float(w[2]), thrust)]

    def orbit_execution_status(self) -> list:
        """While orbiting: the signed radius (> 0 clockwise), the centre (degE7) and its altitude AMSL."""
        v = self.view
        st = v.status
        if st is None or st.mode != Mode.ORBIT or st.orbit_radius == 0.0:
            return []
        lat, lon, alt = self.cfg.home.to_geodetic(*(float(a) for a in st.target_ned))
        return [self.mav.orbit_execution_status_encode(
            v.time_usec(), float(st.orbit_radius), M.MAV_FRAME_GLOBAL,
            _clamp_int(lat * 1e7, -900000000, 900000000), _clamp_int(lon * 1e7, -1800000000, 1800000000),
            float(alt))]

    def debug_vect(self) -> list:
        v = self.view
        if v.status is None:
            return []
        t = int(min(max(v.status.t, 0.0) * 1e6, 2**63 - 1))
        a, r = v.status.dist_accel_ned, v.status.dist_rot
        return [
            self.mav.debug_vect_encode(b"ESO_ACC", t, float(a[0]), float(a[1]), float(a[2])),
            self.mav.debug_vect_encode(b"ESO_ROT", t, float(r[0]), float(r[1]), float(r[2])),
        ]

    def home_position(self) -> list:
        h = self.cfg.home
        return [
            self.mav.home_position_encode(
                int(round(h.lat * 1e7)), int(round(h.lon * 1e7)), int(round(h.alt * 1000)),
                0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, self.view.time_usec(),
            )
        ]

    def gps_global_origin(self) -> list:
        h = self.cfg.home
        return [
            self.mav.gps_global_origin_encode(
                int(round(h.lat * 1e7)), int(round(h.lon * 1e7)), int(round(h.alt * 1000)), self.view.time_usec()
            )
        ]
