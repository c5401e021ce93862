"""Streams from the ground: offboard setpoints, sticks, the target to follow and the ground station's heartbeat.

Each message becomes one record of the wire schema published on
``Keys.setpoint`` (no reply: these are streams): SET_POSITION_TARGET_LOCAL_NED
and SET_POSITION_TARGET_GLOBAL_INT -> :class:`~controller.transport.wire.OffboardSetpointMsg`
(NED about home), SET_ATTITUDE_TARGET -> :class:`~controller.transport.wire.AttitudeSetpointMsg`,
MANUAL_CONTROL -> :class:`~controller.transport.wire.ManualControlMsg`. They are
published in every mode, as PX4 publishes its ``offboard_control_mode``: a
stream received before the switch is what lets OFFBOARD start.

PX4's rules (``mavlink_receiver.cpp``, v1.15), and where this vehicle is stricter:

- LOCAL_NED: as sent, each component with its ignore bit NaN. BODY_NED:
  velocity rotated by the current yaw, acceleration by the attitude (PX4's
  rotations); its position is local NED, as MAVLink defines the frame (PX4
  drops it). LOCAL_OFFSET_NED and BODY_OFFSET_NED (PX4 refuses both; the
  MAVLink frames are flown here): the position is an offset from where the
  vehicle is, in NED, or forward/right/down turned by the current yaw; their
  velocity and acceleration as in LOCAL_NED and BODY_NED. Other frames:
  refused ("coordinate frame N unsupported").
- GLOBAL_INT: only PX4's three frames (GLOBAL_INT AMSL, GLOBAL_RELATIVE_ALT_INT
  above home, GLOBAL_TERRAIN_ALT_INT above the ground, flat at home's
  altitude); any position ignore bit drops the whole position (PX4).
- Refused as PX4 refuses them: an acceleration flagged as a force
  (FORCE_SET), nothing to fly (position, velocity and acceleration all
  ignored). Refused here where PX4 would fail later in its position
  controller (``PositionControl::_inputValid``): an axis with nothing to
  fly, north and east not given in pairs. Refused here where PX4 would take
  a NaN as "not given": a NaN or infinity in a field the mask says is given.
- SET_ATTITUDE_TARGET: the quaternion (body FRD -> NED) unless
  ATTITUDE_IGNORE; body rates when the roll and pitch rates are not ignored
  (the yaw rate alone does not count, as in PX4); collective thrust in
  [0, 1] from ``thrust``, or from ``thrust_body[2]`` (negated) with
  THRUST_BODY_SET when the message carries that extension field (pymavlink
  2.4.50 does not: refused then, rather than flown as zero thrust).
  Refused: neither attitude nor rates (PX4 drops it silently), the throttle
  ignored (PX4 would fly zero thrust), a quaternion far from unit, a thrust
  outside [0, 1].
- MANUAL_CONTROL: x (pitch stick, forward), y (roll stick, right), r (yaw
  stick, right) in [-1000, 1000]; z, the throttle, in [0, 1000] (500
  centred), as QGroundControl and MAVSDK send it and PX4 reads it; INT16_MAX
  (an axis not given) is centred.
- FOLLOW_TARGET -> :class:`~controller.transport.wire.FollowTargetMsg`: the
  target's latitude, longitude and altitude (AMSL) about home and its
  velocity (north, east, down), the fields PX4 reads; the others (``acc``,
  ``attitude_q``, ``rates``, ``position_cov``, ``est_capabilities``,
  ``timestamp``, ``custom_state``) PX4 ignores and so does this vehicle
  (MAVSDK sends NaN there, and only the position bit in ``est_capabilities``
  although it sends a velocity). Refused: a latitude or longitude out of
  range, an altitude not finite or more than 10 km from home's, a velocity
  not finite or faster than ``wire.MAX_TARGET_SPEED`` on an axis (PX4 takes
  the message as it comes). A velocity of (0, 0, 0), MAVLink's "unknown", is
  a standing target, as PX4 fuses it.
- A ground station's HEARTBEAT (type GCS) -> :class:`~controller.transport.wire.GroundLinkMsg`:
  the data link lives (the ``NAV_DLL_ACT`` failsafe).

A refused setpoint is dropped whole, so the vehicle keeps flying the last
good one; the reason goes out as a STATUSTEXT at most once a second per
reason (a flood of bad setpoints cannot flood the ground stations).
"""

from __future__ import annotations

import math
import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from controller.model.state import SIGMA
from controller.transport import wire
from link import attitude
from link.context import Address, LinkContext

__all__ = ["Setpoints", "SetpointRefused", "local_setpoint", "global_setpoint", "attitude_setpoint",
           "manual_control", "follow_target"]

M = mavlink
INT16_UNSET = 32767
THRUST_BODY_SET = 32  # ATTITUDE_TARGET_TYPEMASK_THRUST_BODY_SET (common.xml; not in pymavlink 2.4.50's enum)
REFUSAL_PERIOD_S = 1.0
GCS_PERIOD_S = 0.5  # s: a ground station's heartbeats are passed on at most this often
TARGET_ALT_SPAN_M = 10000.0  # m: a target further above or below home than this is a bad altitude field

_POS = (M.POSITION_TARGET_TYPEMASK_X_IGNORE, M.POSITION_TARGET_TYPEMASK_Y_IGNORE, M.POSITION_TARGET_TYPEMASK_Z_IGNORE)
_VEL = (M.POSITION_TARGET_TYPEMASK_VX_IGNORE, M.POSITION_TARGET_TYPEMASK_VY_IGNORE,
        M.POSITION_TARGET_TYPEMASK_VZ_IGNORE)
_ACC = (M.POSITION_TARGET_TYPEMASK_AX_IGNORE, M.POSITION_TARGET_TYPEMASK_AY_IGNORE,
        M.POSITION_TARGET_TYPEMASK_AZ_IGNORE)
_LOCAL_FRAMES = (M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_LOCAL_OFFSET_NED, M.MAV_FRAME_BODY_NED,
                 M.MAV_FRAME_BODY_OFFSET_NED)
_GLOBAL_FRAMES = (M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)


class SetpointRefused(ValueError):
    """A setpoint the vehicle does not fly (the message says why)."""


def _given(mask: int, bits, values, what: str) -> np.ndarray:
    """The components the mask gives (NaN where ignored); a NaN or infinity in a given one is refused."""
    out = np.full(3, math.nan)
    for k, (bit, v) in enumerate(zip(bits, values)):
        if not mask & bit:
            if not math.isfinite(v):
                raise SetpointRefused(f"{what} {'xyz'[k]} is {v} but not ignored by the type mask")
            out[k] = v
    return out


def _yaw_fields(mask: int, yaw: float, yaw_rate: float) -> tuple[float, float]:
    out = []
    for bit, v, what in ((M.POSITION_TARGET_TYPEMASK_YAW_IGNORE, yaw, "yaw"),
                         (M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE, yaw_rate, "yaw rate")):
        if mask & bit:
            out.append(math.nan)
        elif not math.isfinite(v):
            raise SetpointRefused(f"{what} is {v} but not ignored by the type mask")
        else:
            out.append(float(v))
    return out[0], out[1]


def _check_flyable(pos: np.ndarray, vel: np.ndarray, acc: np.ndarray, mask: int, what: str) -> None:
    has_p, has_v, has_a = np.isfinite(pos), np.isfinite(vel), np.isfinite(acc)
    if not (has_p.any() or has_v.any() or has_a.any()):
        raise SetpointRefused(f"{what} invalid: no position, velocity or acceleration")
    if has_a.any() and mask & M.POSITION_TARGET_TYPEMASK_FORCE_SET:
        raise SetpointRefused(f"{what}: force setpoints not supported")
    for name, has in (("position", has_p), ("velocity", has_v), ("acceleration", has_a)):
        if has[0] != has[1]:
            raise SetpointRefused(f"{what}: north and east {name} must be given together")
    for k in range(3):
        if not (has_p[k] or has_v[k] or has_a[k]):
            raise SetpointRefused(f"{what}: nothing to fly on the {'north east down'.split()[k]} axis")


def _turn_ne(v: np.ndarray, yaw: float) -> np.ndarray:
    """Forward/right/down -> north/east/down by the heading ``yaw`` (down, and NaN components, unchanged)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])


def local_setpoint(m, x_now: np.ndarray | None) -> wire.OffboardSetpointMsg:
    """SET_POSITION_TARGET_LOCAL_NED -> the setpoint in NED about home (module docstring); raises SetpointRefused."""
    what = "SET_POSITION_TARGET_LOCAL_NED"
    frame, mask = int(m.coordinate_frame), int(m.type_mask)
    if frame not in _LOCAL_FRAMES:
        raise SetpointRefused(f"{what} coordinate frame {frame} unsupported")
    pos = _given(mask, _POS, (m.x, m.y, m.z), "position")
    vel = _given(mask, _VEL, (m.vx, m.vy, m.vz), "velocity")
    acc = _given(mask, _ACC, (m.afx, m.afy, m.afz), "acceleration")
    yaw, yaw_rate = _yaw_fields(mask, m.yaw, m.yaw_rate)
    _check_flyable(pos, vel, acc, mask, what)
    body = frame in (M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_OFFSET_NED)
    offset = frame in (M.MAV_FRAME_LOCAL_OFFSET_NED, M.MAV_FRAME_BODY_OFFSET_NED)
    if body or offset:
        if x_now is None:
            raise SetpointRefused(f"{what}: frame {frame} needs the vehicle's state, none yet")
        sigma = np.ascontiguousarray(x_now[SIGMA])
        heading = float(attitude.euler(sigma)[2])
        if body:
            vel = _turn_ne(vel, heading)
            if np.isfinite(acc).any():
                if not np.isfinite(acc).all():
                    raise SetpointRefused(f"{what}: a body-frame acceleration is given whole or not at all")
                acc = attitude.body_to_ned(sigma, acc)
        if offset:
            off = _turn_ne(pos, heading) if frame == M.MAV_FRAME_BODY_OFFSET_NED else pos
            pos = np.asarray(x_now[0:3], dtype=float) + off
    return wire.OffboardSetpointMsg(tuple(map(float, pos)), tuple(map(float, vel)), tuple(map(float, acc)),
                                    yaw, yaw_rate)


def global_setpoint(m, home) -> wire.OffboardSetpointMsg:
    """SET_POSITION_TARGET_GLOBAL_INT -> the setpoint in NED about ``home`` (module docstring)."""
    what = "SET_POSITION_TARGET_GLOBAL_INT"
    frame, mask = int(m.coordinate_frame), int(m.type_mask)
    if frame not in _GLOBAL_FRAMES:
        raise SetpointRefused(f"{what} invalid coordinate frame {frame}")
    if mask & (_POS[0] | _POS[1] | _POS[2]):
        pos = np.full(3, math.nan)
    else:
        lat, lon, alt = m.lat_int * 1e-7, m.lon_int * 1e-7, float(m.alt)
        if not math.isfinite(alt):
            raise SetpointRefused(f"{what}: altitude is {alt}")
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise SetpointRefused(f"{what}: latitude {lat:g} / longitude {lon:g} out of range")
        amsl = alt if frame == M.MAV_FRAME_GLOBAL_INT else home.alt + alt
        pos = np.array(home.to_ned(lat, lon, amsl), dtype=float)
    vel = _given(mask, _VEL, (m.vx, m.vy, m.vz), "velocity")
    acc = _given(mask, _ACC, (m.afx, m.afy, m.afz), "acceleration")
    yaw, yaw_rate = _yaw_fields(mask, m.yaw, m.yaw_rate)
    _check_flyable(pos, vel, acc, mask, what)
    return wire.OffboardSetpointMsg(tuple(map(float, pos)), tuple(map(float, vel)), tuple(map(float, acc)),
                                    yaw, yaw_rate)


def attitude_setpoint(m) -> wire.AttitudeSetpointMsg:
    """SET_ATTITUDE_TARGET -> an attitude (MRP), body rates and the normalised thrust (module docstring)."""
    what = "SET_ATTITUDE_TARGET"
    mask = int(m.type_mask)
    has_attitude = not mask & M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
    rates = not mask & (M.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                        | M.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE)
    if not (has_attitude or rates):
        raise SetpointRefused(f"{what}: neither an attitude nor body rates")
    if mask & THRUST_BODY_SET:
        tb = getattr(m, "thrust_body", None)
        if tb is None:  # pymavlink 2.4.50 does not carry the extension field
            raise SetpointRefused(f"{what}: THRUST_BODY_SET without a thrust_body field: send thrust instead")
        if not all(math.isfinite(v) for v in tb):
            raise SetpointRefused(f"{what}: thrust_body not finite")
        thrust = -float(tb[2])
    elif mask & M.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE:
        raise SetpointRefused(f"{what}: throttle ignored (no thrust to fly)")
    else:
        thrust = float(m.thrust)
    if not (math.isfinite(thrust) and 0.0 <= thrust <= 1.0):
        raise SetpointRefused(f"{what}: thrust {thrust} outside [0, 1]")
    sigma = (math.nan,) * 3
    if has_attitude:
        q = np.asarray(m.q, dtype=float)
        n = float(np.linalg.norm(q)) if np.all(np.isfinite(q)) else math.nan
        if not (math.isfinite(n) and abs(n - 1.0) < 0.1):
            raise SetpointRefused(f"{what}: quaternion {list(np.round(q, 3))} is not a unit quaternion")
        sigma = tuple(float(v) for v in attitude.mrp_of_quaternion(q / n))
    body_rates = (math.nan,) * 3
    if rates:
        values = []
        for bit, v, axis in ((M.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE, m.body_roll_rate, "roll"),
                             (M.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE, m.body_pitch_rate, "pitch"),
                             (M.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE, m.body_yaw_rate, "yaw")):
            if mask & bit:
                values.append(math.nan if has_attitude else 0.0)  # rates alone: an ignored one is 0
            elif not math.isfinite(v):
                raise SetpointRefused(f"{what}: {axis} rate is {v} but not ignored")
            else:
                values.append(float(v))
        body_rates = tuple(values)
    elif not mask & M.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE and math.isfinite(m.body_yaw_rate):
        body_rates = (0.0, 0.0, float(m.body_yaw_rate))  # the yaw rate fed forward with an attitude
    return wire.AttitudeSetpointMsg(sigma, body_rates, thrust)


def manual_control(m) -> wire.ManualControlMsg:
    """MANUAL_CONTROL -> sticks in [-1, 1] (z: throttle 0..1000, 500 centred, to up [-1, 1])."""

    def axis(v: int, centre: float = 0.0, scale: float = 1000.0) -> float:
        if v == INT16_UNSET:
            return 0.0
        return min(max((float(v) - centre) / scale, -1.0), 1.0)

    return wire.ManualControlMsg(axis(m.x), axis(m.y), axis(m.z, 500.0, 500.0), axis(m.r), int(m.buttons) & 0xFFFF)


def follow_target(m, home) -> wire.FollowTargetMsg:
    """FOLLOW_TARGET -> the target's position (NED about ``home``) and velocity (module docstring)."""
    what = "FOLLOW_TARGET"
    lat, lon, alt = m.lat * 1e-7, m.lon * 1e-7, float(m.alt)
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise SetpointRefused(f"{what}: latitude {lat:g} / longitude {lon:g} out of range")
    if not (math.isfinite(alt) and abs(alt - home.alt) <= TARGET_ALT_SPAN_M):
        raise SetpointRefused(f"{what}: altitude {alt:g} m AMSL not finite or over {TARGET_ALT_SPAN_M:g} m from "
                              f"home's {home.alt:g} m")
    vel = tuple(float(v) for v in m.vel)
    if not all(math.isfinite(v) and abs(v) <= wire.MAX_TARGET_SPEED for v in vel):
        raise SetpointRefused(f"{what}: velocity {[round(v, 3) for v in vel]} not finite or over "
                              f"{wire.MAX_TARGET_SPEED:g} m/s")
    return wire.FollowTargetMsg(tuple(map(float, home.to_ned(lat, lon, alt))), vel)


class Setpoints:
    """The handlers of the ground's streams (module docstring)."""

    def __init__(self, ctx: LinkContext) -> None:
        self.ctx = ctx
        self.published = 0
        self.refused = 0
        self._said: dict[str, float] = {}
        self._gcs_told: dict[int, float] = {}

    def _publish(self, msg) -> None:
        r = self.ctx.remote
        if r is None:
            return
        r.publish_setpoint(msg.encode())
        self.published += 1

    def _refuse(self, exc: Exception) -> None:
        self.refused += 1
        text = str(exc)
        key = text.split(":", 1)[0] + text[:24]
        now = time.monotonic()
        if now - self._said.get(key, -math.inf) >= REFUSAL_PERIOD_S:
            if len(self._said) > 64:
                self._said.clear()
            self._said[key] = now
            self.ctx.statustext(M.MAV_SEVERITY_CRITICAL, text)

    def _x_now(self) -> np.ndarray | None:
        st = self.ctx.view.state
        return None if st is None else np.asarray(st.x, dtype=float)

    def handle_set_position_target_local_ned(self, m, addr: Address) -> None:
        try:
            self._publish(local_setpoint(m, self._x_now()))
        except SetpointRefused as exc:
            self._refuse(exc)

    def handle_set_position_target_global_int(self, m, addr: Address) -> None:
        try:
            self._publish(global_setpoint(m, self.ctx.cfg.home))
        except SetpointRefused as exc:
            self._refuse(exc)

    def handle_set_attitude_target(self, m, addr: Address) -> None:
        try:
            self._publish(attitude_setpoint(m))
        except SetpointRefused as exc:
            self._refuse(exc)

    def handle_follow_target(self, m, addr: Address) -> None:
        try:
            self._publish(follow_target(m, self.ctx.cfg.home))
        except SetpointRefused as exc:
            self._refuse(exc)

    def handle_manual_control(self, m, addr: Address) -> None:
        if m.target not in (0, self.ctx.cfg.sysid):
            return
        self._publish(manual_control(m))

    def heartbeat(self, m) -> None:
        """A ground station's HEARTBEAT: the data link lives (told at most every ``GCS_PERIOD_S`` per station)."""
        if m.type != M.MAV_TYPE_GCS:
            return
        sysid, now = m.get_srcSystem(), time.monotonic()
        if now - self._gcs_told.get(sysid, -math.inf) < GCS_PERIOD_S:
            return
        if len(self._gcs_told) > 64:
            self._gcs_told.clear()
        self._gcs_told[sysid] = now
        self._publish(wire.GroundLinkMsg(sysid))
