"""Telemetry streams: what the vehicle sends unasked, and at what rate.

Each stream is one MAVLink message with a default rate. Rates change with
SET_MESSAGE_INTERVAL (per message, MAVLink's current way) and with
REQUEST_DATA_STREAM (per MAV_DATA_STREAM group, the older way MAVProxy still
uses). Rates are per wall-clock second, whatever the simulation speed; the
timestamps inside the messages are simulated time. A stream that falls behind
(a busy loop, a flood of input) skips ahead instead of bursting.

Messages: HEARTBEAT, SYS_STATUS, ATTITUDE, ATTITUDE_QUATERNION,
LOCAL_POSITION_NED, GLOBAL_POSITION_INT, GPS_RAW_INT, HOME_POSITION,
GPS_GLOBAL_ORIGIN, VFR_HUD, EXTENDED_SYS_STATE, POSITION_TARGET_LOCAL_NED (the
reference the controller tracks), MISSION_CURRENT, and the controller's ESO
disturbance estimates as DEBUG_VECT ``ESO_ACC`` (translational, m/s^2, NED)
and ``ESO_ROT`` (rotational, rad/s^2, body).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

from pymavlink.dialects.v20 import common as mavlink

from controller.model.enums import Mode
from controller.model.state import REF_ACC, REF_POS, REF_VEL, REF_YAW, REF_YAW_RATE
from link import modes

if TYPE_CHECKING:
    from link.adapter import Adapter

M = mavlink
MAX_RATE_HZ = 200.0  # a faster request is clamped to this

_SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | M.MAV_SYS_STATUS_SENSOR_GPS | M.MAV_SYS_STATUS_AHRS
)
_CONTROL = (
    M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | M.MAV_SYS_STATUS_SENSOR_YAW_POSITION | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
)
_FENCE = M.MAV_SYS_STATUS_GEOFENCE  # no fence, but "present, enabled, healthy" keeps tools quiet
_PREARM = M.MAV_SYS_STATUS_PREARM_CHECK


@dataclass(frozen=True)
class StreamSpec:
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
    "HOME_POSITION": StreamSpec(M.MAVLINK_MSG_ID_HOME_POSITION, 0.5, None),
    "GPS_GLOBAL_ORIGIN": StreamSpec(M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, 0.2, None),
}
BY_ID = {spec.msg_id: name for name, spec in STREAMS.items()}


def _clamp_int(v: float, lo: int, hi: int) -> int:
    if not math.isfinite(v):
        return lo
    return int(min(max(round(v), lo), hi))


class Telemetry:
    """The streams of one adapter."""

    def __init__(self, adapter: "Adapter") -> None:
        self.a = adapter
        self.view = adapter.view
        now = time.monotonic()
        self.interval: dict[str, float | None] = {n: 1.0 / s.default_hz for n, s in STREAMS.items()}
        # Stagger first sends so a second's worth of streams doesn't leave in one burst.
        self.due: dict[str, float] = {n: now + 0.01 * i for i, n in enumerate(STREAMS)}
        self._builders: dict[str, Callable[[], list]] = {
            n: getattr(self, "build_" + n.lower()) for n in STREAMS
        }
        self.sent: dict[str, int] = {n: 0 for n in STREAMS}

    # ----------------------------------------------------------------- timing
    def next_deadline(self) -> float:
        live = [self.due[n] for n, iv in self.interval.items() if iv is not None]
        return min(live) if live else time.monotonic() + 1.0

    def tick(self, now: float) -> None:
        for n, iv in self.interval.items():
            if iv is None or now < self.due[n]:
                continue
            nxt = self.due[n] + iv
            self.due[n] = nxt if nxt > now else now + iv  # skip ahead rather than burst
            self.send_now(n)

    def send_now(self, name: str) -> bool:
        msgs = self._builders[name]()
        for m in msgs:
            self.a.send(m)
        self.sent[name] += len(msgs)
        return bool(msgs)

    def send_message_id(self, msg_id: int) -> bool:
        """Send one message of a streamable id now (REQUEST_MESSAGE); False if not one of ours."""
        name = BY_ID.get(msg_id)
        if name is None:
            return False
        self.send_now(name)
        return True

    def set_interval(self, msg_id: int, interval_us: float) -> int:
        """SET_MESSAGE_INTERVAL semantics; returns a MAV_RESULT."""
        name = BY_ID.get(int(msg_id)) if math.isfinite(msg_id) else None
        if name is None:
            return M.MAV_RESULT_UNSUPPORTED
        if not math.isfinite(interval_us):
            return M.MAV_RESULT_DENIED
        if interval_us == -1:
            self.interval[name] = None
        elif interval_us == 0:
            self.interval[name] = 1.0 / STREAMS[name].default_hz
        elif interval_us > 0:
            self.interval[name] = max(interval_us * 1e-6, 1.0 / MAX_RATE_HZ)
        else:
            return M.MAV_RESULT_DENIED
        self.due[name] = time.monotonic()
        return M.MAV_RESULT_ACCEPTED

    def get_interval_us(self, msg_id: int) -> int | None:
        """Current interval (us; -1 disabled) or None when the id is not streamed."""
        name = BY_ID.get(msg_id)
        if name is None:
            return None
        iv = self.interval[name]
        return -1 if iv is None else int(round(iv * 1e6))

    def handle_request_data_stream(self, msg, addr) -> None:
        """REQUEST_DATA_STREAM: set (or stop) every stream of a MAV_DATA_STREAM group."""
        rate = msg.req_message_rate
        for name, spec in STREAMS.items():
            if spec.group is None:
                continue
            if msg.req_stream_id not in (M.MAV_DATA_STREAM_ALL, spec.group):
                continue
            if msg.start_stop == 0 or rate == 0:
                self.interval[name] = None
            else:
                self.interval[name] = max(1.0 / rate, 1.0 / MAX_RATE_HZ)
                self.due[name] = time.monotonic()

    # --------------------------------------------------------------- builders
    def system_status(self) -> int:
        v = self.view
        if (v.controller_seen and not v.controller_alive) or (v.sim_seen and not v.sim_alive):
            return M.MAV_STATE_CRITICAL
        if not (v.controller_alive and v.sim_alive):
            return M.MAV_STATE_BOOT if not (v.controller_seen or v.sim_seen) else M.MAV_STATE_CRITICAL
        return M.MAV_STATE_ACTIVE if v.armed else M.MAV_STATE_STANDBY

    def build_heartbeat(self) -> list:
        v = self.view
        return [
            self.a.mav.heartbeat_encode(
                M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, modes.base_mode(v.mode, v.armed),
                modes.custom_mode(v.mode), self.system_status(),
            )
        ]

    def build_sys_status(self) -> list:
        v = self.view
        present = _SENSORS | _CONTROL | _FENCE | _PREARM
        health = _FENCE
        if v.sim_alive and v.state_fresh():
            health |= _SENSORS
        if v.controller_alive:
            health |= _CONTROL
        if v.sim_alive and v.controller_alive:
            health |= _PREARM
        st = self.a.stats
        return [
            self.a.mav.sys_status_encode(
                present, present, health, 0, 0xFFFF, -1, -1, 0,
                min(st.bad_frames, 0xFFFF), 0, 0, 0, 0,
            )
        ]

    def build_gps_raw_int(self) -> list:
        v = self.view
        if v.state is None:
            return [self.a.mav.gps_raw_int_encode(v.time_usec(), M.GPS_FIX_TYPE_NO_FIX, 0, 0, 0,
                                                  0xFFFF, 0xFFFF, 0xFFFF, 0xFFFF, 0)]
        lat, lon, alt = v.geodetic()
        vel = v.vel_ned()
        gs = math.hypot(vel[0], vel[1])
        cog = math.degrees(math.atan2(vel[1], vel[0])) % 360.0 if gs > 0.2 else 0.0
        fix = M.GPS_FIX_TYPE_3D_FIX if v.state_fresh() else M.GPS_FIX_TYPE_NO_FIX
        return [
            self.a.mav.gps_raw_int_encode(
                v.time_usec(), fix, _clamp_int(lat * 1e7, -900000000, 900000000),
                _clamp_int(lon * 1e7, -1800000000, 1800000000), _clamp_int(alt * 1000, -2**31, 2**31 - 1),
                80, 120, _clamp_int(gs * 100, 0, 0xFFFE), _clamp_int(cog * 100, 0, 35999), 14,
            )
        ]

    def build_mission_current(self) -> list:
        seq, total, state = self.a.missions.current_for_telemetry()
        return [self.a.mav.mission_current_encode(seq, total, state, 0)]

    def build_extended_sys_state(self) -> list:
        v = self.view
        if v.state is None:
            landed = M.MAV_LANDED_STATE_UNDEFINED
        elif v.on_ground:
            landed = M.MAV_LANDED_STATE_ON_GROUND
        elif v.mode == Mode.TAKEOFF:
            landed = M.MAV_LANDED_STATE_TAKEOFF
        elif v.mode == Mode.LAND:
            landed = M.MAV_LANDED_STATE_LANDING
        else:
            landed = M.MAV_LANDED_STATE_IN_AIR
        return [self.a.mav.extended_sys_state_encode(M.MAV_VTOL_STATE_UNDEFINED, landed)]

    def build_attitude(self) -> list:
        v = self.view
        if v.state is None:
            return []
        r, p, y = (float(a) for a in v.euler())
        w = v.omega_body()
        return [self.a.mav.attitude_encode(v.time_boot_ms(), r, p, y, float(w[0]), float(w[1]), float(w[2]))]

    def build_attitude_quaternion(self) -> list:
        v = self.view
        if v.state is None:
            return []
        q = v.quaternion()
        w = v.omega_body()
        return [self.a.mav.attitude_quaternion_encode(
            v.time_boot_ms(), q[0], q[1], q[2], q[3], float(w[0]), float(w[1]), float(w[2]))]

    def build_local_position_ned(self) -> list:
        v = self.view
        if v.state is None:
            return []
        p, vel = v.pos_ned(), v.vel_ned()
        return [self.a.mav.local_position_ned_encode(v.time_boot_ms(), *(float(a) for a in p),
                                                     *(float(a) for a in vel))]

    def build_global_position_int(self) -> list:
        v = self.view
        if v.state is None:
            return []
        lat, lon, alt = v.geodetic()
        vel = v.vel_ned()
        rel = -float(v.pos_ned()[2])
        return [
            self.a.mav.global_position_int_encode(
                v.time_boot_ms(), _clamp_int(lat * 1e7, -900000000, 900000000),
                _clamp_int(lon * 1e7, -1800000000, 1800000000), _clamp_int(alt * 1000, -2**31, 2**31 - 1),
                _clamp_int(rel * 1000, -2**31, 2**31 - 1), _clamp_int(vel[0] * 100, -32768, 32767),
                _clamp_int(vel[1] * 100, -32768, 32767), _clamp_int(vel[2] * 100, -32768, 32767),
                _clamp_int(v.heading_deg() * 100, 0, 35999),
            )
        ]

    def build_vfr_hud(self) -> list:
        v = self.view
        if v.state is None:
            return []
        vel = v.vel_ned()
        gs = math.hypot(vel[0], vel[1])
        _, _, alt = v.geodetic()
        throttle = _clamp_int(100.0 * v.thrust_n() / self.a.cfg.thrust_max, 0, 100)
        return [self.a.mav.vfr_hud_encode(gs, gs, _clamp_int(v.heading_deg(), 0, 359), throttle, alt,
                                          -float(vel[2]))]

    def build_position_target_local_ned(self) -> list:
        v = self.view
        if v.status is None:
            return []
        ref = v.status.reference
        p, vel, acc = ref[REF_POS], ref[REF_VEL], ref[REF_ACC]
        return [
            self.a.mav.position_target_local_ned_encode(
                int(min(max(v.status.t, 0.0) * 1000, 2**32 - 1)), M.MAV_FRAME_LOCAL_NED, 0,
                *(float(a) for a in p), *(float(a) for a in vel), *(float(a) for a in acc),
                float(ref[REF_YAW]), float(ref[REF_YAW_RATE]),
            )
        ]

    def build_debug_vect(self) -> list:
        v = self.view
        if v.status is None:
            return []
        t = int(min(max(v.status.t, 0.0) * 1e6, 2**63 - 1))
        a, r = v.status.dist_accel_ned, v.status.dist_rot
        return [
            self.a.mav.debug_vect_encode(b"ESO_ACC", t, float(a[0]), float(a[1]), float(a[2])),
            self.a.mav.debug_vect_encode(b"ESO_ROT", t, float(r[0]), float(r[1]), float(r[2])),
        ]

    def build_home_position(self) -> list:
        h = self.a.cfg.home
        return [
            self.a.mav.home_position_encode(
                int(round(h.lat * 1e7)), int(round(h.lon * 1e7)), int(round(h.alt * 1000)),
                0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, self.view.time_usec(),
            )
        ]

    def build_gps_global_origin(self) -> list:
        h = self.a.cfg.home
        return [
            self.a.mav.gps_global_origin_encode(
                int(round(h.lat * 1e7)), int(round(h.lon * 1e7)), int(round(h.alt * 1000)), self.view.time_usec()
            )
        ]
