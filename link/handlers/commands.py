"""COMMAND_LONG, COMMAND_INT and SET_MODE: every command gets its COMMAND_ACK, as PX4 answers it.

Vehicle commands go to the controller as :class:`controller.transport.wire.CommandRequest`
(a zenoh query, positions converted to NED about home); the ack is sent when
its :class:`controller.transport.wire.Reply` arrives, with the reply's result
mapped to a MAV_RESULT. A client that repeats a command while it is in
flight (MAVLink's retransmission with a higher ``confirmation``, or
QGroundControl's three SET_MODE messages) is answered once, by the one ack.
Commands the adapter answers itself (message rates, requests for messages,
capabilities, home) are acked at once. Anything else: MAV_RESULT_UNSUPPORTED,
DO_CHANGE_SPEED as a command too (PX4 changes the mission's cruise speed at once;
here a mission is planned whole at its start, so its DO_CHANGE_SPEED items are flown).

PX4's conventions (v1.15, ``Commander.cpp`` and ``navigator_main.cpp``):

- ARM_DISARM: param1 1 arm / 0 disarm; param2 21196 forces.
- NAV_TAKEOFF: param7 is the altitude **above mean sea level** (COMMAND_LONG
  and COMMAND_INT alike, whatever the frame says: see below); NaN:
  ``MIS_TAKEOFF_ALT`` above home. A takeoff below
  the vehicle is refused (PX4 raises it to ``MIS_TAKEOFF_ALT`` instead and
  complains; refusing says the same thing without flying somewhere nobody
  asked for).
- NAV_RETURN_TO_LAUNCH: AUTO.RTL. NAV_LAND: AUTO.LAND here.
- DO_SET_MODE and the SET_MODE message: the mode table of :mod:`link.modes`.
- DO_REPOSITION (long or int): param1 ground speed (-1: default), param2
  MAV_DO_REPOSITION_FLAGS_CHANGE_MODE (switch to AUTO.LOITER; without it
  the go-to is taken only in AUTO.LOITER already: PX4's navigator does that
  too, though its commander then acks UNSUPPORTED), param4 yaw in radians
  (PX4 and MAVSDK use radians where common.xml says degrees; NaN: along
  the way), param5/6 latitude/longitude, param7 altitude AMSL; NaN
  latitude/longitude keep the horizontal position (QGC's change altitude), NaN
  altitude keeps the altitude, all NaN is a pause (hold here).
- DO_ORBIT: param1 radius (m, > 0 clockwise, NaN default), param2 speed
  (m/s), param3 MAV_ORBIT_YAW_BEHAVIOUR, param4 orbits (PX4 ignores it, and so
  do we: circle until told otherwise), param5/6 the centre (NaN: where the
  vehicle is), param7 altitude AMSL (NaN: keep).
- NAV_GUIDED_ENABLE: param1 > 0.5 enters OFFBOARD, otherwise leaves it for
  AUTO.LOITER (PX4 v1.14 dropped this command; older PX4 and the issue's
  clients use it).
- INJECT_FAILURE: param1 FAILURE_UNIT, param2 FAILURE_TYPE, param3 the
  instance (0 all), rounded as PX4 rounds them, to the simulator as a
  :class:`controller.transport.wire.FailureRequest` (it owns the sensors and
  motors and ``SYS_FAILURE_EN``: :mod:`sitl.sensors.failures` says what is
  supported). Departure: a unit nothing simulates is UNSUPPORTED (PX4 sends no ack).
- MISSION_START: param1 is the first MAVLink item sequence number (0: the
  first flyable item); mapped to the controller's item index by the mission
  protocol (the ``seq_to_index`` it hands over).

Positions: COMMAND_LONG carries latitude and longitude in degrees (float);
COMMAND_INT carries them as degE7 integers, INT32_MAX meaning "not given"
(NaN). The altitude is **AMSL in every global frame**: PX4's
``mavlink_receiver`` copies COMMAND_INT's z into param7 and ignores the
frame, and clients count on it (MAVSDK's ``do_orbit`` sends
MAV_FRAME_GLOBAL_RELATIVE_ALT with an AMSL z; MAVProxy's ``guided`` sends
its frame with the number typed, which PX4 flies as AMSL). A position below
home is refused with a STATUSTEXT saying that z is AMSL (PX4 would fly
into the ground). Local frames: MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME (PX4
would read them as global too). A value
out of range (latitude beyond 90, an infinity, a radius below 1 m) is
MAV_RESULT_DENIED with a STATUSTEXT saying which, and the flight goes on
unaffected. A mode switch the vehicle cannot make now is
MAV_RESULT_TEMPORARILY_REJECTED, as PX4's commander answers it.

AUTOPILOT_VERSION reports the PX4 release whose behaviour this vehicle follows
(:data:`~controller.model.identity.PX4_VERSION`) as the flight software version, and this project's version
in the middleware and OS fields; its capability bits say exactly what is
supported (:data:`CAPABILITIES`). PROTOCOL_VERSION (REQUEST_MESSAGE 300 or
REQUEST_PROTOCOL_VERSION) is answered with MAVLink 2.

Over 500 lines (by a few): one table of every COMMAND_LONG / COMMAND_INT the vehicle takes, each
with PX4's parameter checks next to it.
"""

from __future__ import annotations

import math
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink

from controller.autopilot.mission.capability import CAPABILITY
from controller.model.enums import Command, Mode, Result
from controller.model.identity import PX4_VERSION, project_version, software_hash, sw_version
from controller.transport import wire
from link import modes
from link.context import Address, LinkContext
from link.dialect import (MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME, MAVLINK_MSG_ID_PROTOCOL_VERSION,
                          MAVLink_protocol_version_message)
from link.streams.messages import BY_ID as STREAM_IDS

__all__ = ["Commands", "FORCE_MAGIC", "CAPABILITIES", "PX4_VERSION", "sw_version"]

M = mavlink
FORCE_MAGIC = 21196
INT_UNSET = 2**31 - 1  # COMMAND_INT x / y: "not given"

#: What AUTOPILOT_VERSION says is supported: nothing more (no FTP, terrain, actuator targets, flight termination).
CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)

_RESULT = {
    Result.ACCEPTED: M.MAV_RESULT_ACCEPTED,
    Result.DENIED: M.MAV_RESULT_DENIED,
    Result.FAILED: M.MAV_RESULT_FAILED,
    Result.UNSUPPORTED: M.MAV_RESULT_UNSUPPORTED,
    Result.INVALID: M.MAV_RESULT_DENIED,
    Result.UNKNOWN: M.MAV_RESULT_DENIED,
    Result.NO_SPACE: M.MAV_RESULT_DENIED,
    Result.TEMPORARILY_REJECTED: M.MAV_RESULT_TEMPORARILY_REJECTED,
}
#: Commands that switch modes: a switch refused for now is TEMPORARILY_REJECTED (PX4's commander).
_MODE_SWITCHES = frozenset({
    M.MAV_CMD_DO_SET_MODE, M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_LAND, M.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    M.MAV_CMD_DO_REPOSITION, M.MAV_CMD_DO_ORBIT, M.MAV_CMD_NAV_GUIDED_ENABLE, M.MAV_CMD_MISSION_START,
    M.MAV_CMD_NAV_LOITER_UNLIM, M.MAV_CMD_DO_PAUSE_CONTINUE,
})
#: COMMAND_INT frames whose x, y are degE7 (z AMSL in all of them: PX4 ignores the frame).
_GLOBAL = (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
           M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)


def _cmd_name(cmd: int) -> str:
    e = M.enums["MAV_CMD"].get(cmd)
    return e.name.replace("MAV_CMD_", "") if e is not None else str(cmd)


class Refused(Exception):
    """A command refused by the adapter: its MAV_RESULT and the STATUSTEXT saying why ("" for none)."""

    def __init__(self, result: int, text: str = "") -> None:
        super().__init__(text)
        self.result, self.text = result, text


class Origin:
    """A command as received: which, from whom (for its ack), in which frame (COMMAND_INT, else None)."""

    __slots__ = ("command", "sysid", "compid", "frame")

    def __init__(self, command: int, sysid: int, compid: int, frame: int | None) -> None:
        self.command, self.sysid, self.compid, self.frame = command, sysid, compid, frame


class Commands:
    """COMMAND_LONG, COMMAND_INT and SET_MODE handlers.

    Parameters
    ----------
    ctx : LinkContext
    seq_to_index : callable
        MAVLink mission sequence number -> the controller's item index (the mission protocol's).
    set_interval, get_interval_us : callable
        SET_MESSAGE_INTERVAL and GET_MESSAGE_INTERVAL on the telemetry streams
        (:meth:`link.streams.scheduler.Streams.set_interval`, ``get_interval_us``).
    """

    def __init__(self, ctx: LinkContext, *, seq_to_index: Callable[[int], int],
                 set_interval: Callable[[float, float], int],
                 get_interval_us: Callable[[int], int | None]) -> None:
        self.ctx = ctx
        self.seq_to_index = seq_to_index
        self.set_interval = set_interval
        self.get_interval_us = get_interval_us
        self._inflight: set[tuple[int, int, int]] = set()
        self._table = {
            M.MAV_CMD_COMPONENT_ARM_DISARM: self.cmd_arm_disarm,
            M.MAV_CMD_NAV_TAKEOFF: self.cmd_takeoff,
            M.MAV_CMD_NAV_LAND: self.cmd_land,
            M.MAV_CMD_NAV_RETURN_TO_LAUNCH: self.cmd_return_to_launch,
            M.MAV_CMD_MISSION_START: self.cmd_mission_start,
            M.MAV_CMD_DO_SET_MODE: self.cmd_set_mode,
            M.MAV_CMD_DO_SET_MISSION_CURRENT: self.cmd_set_mission_current,
            M.MAV_CMD_DO_PAUSE_CONTINUE: self.cmd_pause_continue,
            M.MAV_CMD_NAV_LOITER_UNLIM: self.cmd_hold,
            M.MAV_CMD_DO_REPOSITION: self.cmd_reposition,
            M.MAV_CMD_DO_ORBIT: self.cmd_orbit,
            M.MAV_CMD_NAV_GUIDED_ENABLE: self.cmd_guided_enable,
            M.MAV_CMD_SET_MESSAGE_INTERVAL: self.cmd_set_message_interval,
            M.MAV_CMD_GET_MESSAGE_INTERVAL: self.cmd_get_message_interval,
            M.MAV_CMD_REQUEST_MESSAGE: self.cmd_request_message,
            M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self.cmd_request_autopilot_capabilities,
            M.MAV_CMD_REQUEST_PROTOCOL_VERSION: self.cmd_request_protocol_version,
            M.MAV_CMD_GET_HOME_POSITION: self.cmd_get_home_position,
            M.MAV_CMD_DO_SET_HOME: self.cmd_set_home,
            M.MAV_CMD_INJECT_FAILURE: self.cmd_inject_failure,
        }

    # -------------------------------------------------------------- handlers
    def handle_command_long(self, m, addr: Address) -> None:
        p = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
        self._dispatch(Origin(m.command, m.get_srcSystem(), m.get_srcComponent(), None), p)

    def handle_command_int(self, m, addr: Address) -> None:
        # x, y are integers (degE7 in global frames, INT32_MAX: not given); z is a float.
        x = math.nan if m.x == INT_UNSET else float(m.x)
        y = math.nan if m.y == INT_UNSET else float(m.y)
        p = (m.param1, m.param2, m.param3, m.param4, x, y, m.z)
        self._dispatch(Origin(m.command, m.get_srcSystem(), m.get_srcComponent(), m.frame), p)

    def handle_set_mode(self, m, addr: Address) -> None:
        """The SET_MODE message (QGroundControl's way for PX4): DO_SET_MODE with the same table, acked as it."""
        if m.target_system not in (0, self.ctx.cfg.sysid):
            return
        main, sub = modes.unpack(int(m.custom_mode))
        p = (float(m.base_mode), float(main), float(sub), 0.0, 0.0, 0.0, 0.0)
        self._dispatch(Origin(M.MAV_CMD_DO_SET_MODE, m.get_srcSystem(), m.get_srcComponent(), None), p)

    def _dispatch(self, cmd: Origin, p) -> None:
        key = (cmd.sysid, cmd.compid, cmd.command)
        if key in self._inflight:
            return  # a retransmission: the pending ack answers it
        fn = self._table.get(cmd.command)
        if fn is None:
            self.ack(cmd, M.MAV_RESULT_UNSUPPORTED)
            return
        try:
            result = fn(cmd, p)
        except Refused as exc:
            if exc.text:
                self.ctx.statustext(M.MAV_SEVERITY_WARNING, f"{_cmd_name(cmd.command)}: {exc.text}")
            result = exc.result
        if result is not None:
            self.ack(cmd, result)

    def ack(self, cmd: Origin, result: int) -> None:
        self.ctx.send(self.ctx.mav.command_ack_encode(cmd.command, result, 0, 0, cmd.sysid, cmd.compid))

    def forward(self, cmd: Origin, req, *, sim: bool = False) -> None:
        """Send ``req`` to the controller (``sim``: to the simulator); ack when it answers (a :class:`wire.Reply`)."""
        key = (cmd.sysid, cmd.compid, cmd.command)
        if self.ctx.remote is None:
            self.ctx.statustext(M.MAV_SEVERITY_ERROR, f"{_cmd_name(cmd.command)}: no controller link")
            self.ack(cmd, M.MAV_RESULT_FAILED)
            return
        self._inflight.add(key)

        def done(payload: bytes | None, err: str) -> None:
            self._inflight.discard(key)
            if payload is None:
                self.ctx.statustext(M.MAV_SEVERITY_ERROR, f"{_cmd_name(cmd.command)} failed: {err}")
                self.ack(cmd, M.MAV_RESULT_FAILED)
                return
            try:
                rep = wire.Reply.decode(payload)
            except wire.WireError as exc:
                self.ctx.statustext(M.MAV_SEVERITY_ERROR, f"{_cmd_name(cmd.command)}: bad reply ({exc})")
                self.ack(cmd, M.MAV_RESULT_FAILED)
                return
            if rep.result != Result.ACCEPTED and rep.text:
                self.ctx.statustext(M.MAV_SEVERITY_WARNING, f"{_cmd_name(cmd.command)}: {rep.text}")
            result = _RESULT[rep.result]
            if rep.result == Result.DENIED and cmd.command in _MODE_SWITCHES:
                result = M.MAV_RESULT_TEMPORARILY_REJECTED
            self.ack(cmd, result)

        self.ctx.remote.request(req.encode(), done, sim=sim)

    # ------------------------------------------------------------ positions
    @staticmethod
    def _finite_or_nan(p, which: range, what: str) -> None:
        for i in which:
            if math.isinf(p[i]):
                raise Refused(M.MAV_RESULT_DENIED, f"param{i + 1} ({what}) is infinite")

    def _position(self, cmd: Origin, p) -> tuple[float, float, float]:
        """Params 5, 6, 7 (or x, y, z) as (north, east, down) m about home; NaN where not given."""
        self._finite_or_nan(p, range(4, 7), "position")
        self._check_frame(cmd)
        if cmd.frame is None:  # COMMAND_LONG: degrees
            lat, lon, alt = p[4], p[5], p[6]
        else:  # COMMAND_INT: degE7; z AMSL whatever the frame (PX4)
            lat, lon, alt = p[4] * 1e-7, p[5] * 1e-7, p[6]
        home = self.ctx.cfg.home
        horizontal = math.isfinite(lat) and math.isfinite(lon)  # one of them alone: kept, as PX4 does
        if horizontal and not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise Refused(M.MAV_RESULT_DENIED, f"latitude {lat:g} / longitude {lon:g} out of range")
        rel = alt - home.alt if math.isfinite(alt) else math.nan
        if rel < 0.0:
            raise Refused(M.MAV_RESULT_DENIED, self._below_home(cmd, alt))
        if horizontal:
            n, e, d = home.to_ned(lat, lon, home.alt + (rel if math.isfinite(rel) else 0.0))
            return n, e, (d if math.isfinite(rel) else math.nan)
        return math.nan, math.nan, (-rel if math.isfinite(rel) else math.nan)

    # -------------------------------------------------------------- vehicle
    def cmd_arm_disarm(self, cmd: Origin, p):
        force = p[1] == FORCE_MAGIC
        if p[0] == 1.0:
            self.forward(cmd, wire.CommandRequest(Command.ARM, force))
        elif p[0] == 0.0:
            self.forward(cmd, wire.CommandRequest(Command.DISARM, force))
        else:
            return M.MAV_RESULT_DENIED
        return None

    @staticmethod
    def _check_frame(cmd: Origin) -> None:
        """COMMAND_INT in a local frame: refused (x, y are read as degE7, z as AMSL, in every global frame)."""
        if cmd.frame is not None and cmd.frame not in _GLOBAL:
            name = M.enums["MAV_FRAME"].get(cmd.frame)
            raise Refused(MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME,
                          f"frame {name.name if name else cmd.frame} unsupported: use a GLOBAL frame")

    def _below_home(self, cmd: Origin, alt: float) -> str:
        home_alt = self.ctx.cfg.home.alt
        said = "" if cmd.frame is None else " whatever COMMAND_INT's frame says"
        return (f"altitude {alt:.1f} m AMSL is below home ({home_alt:.1f} m AMSL): z is AMSL{said}, as PX4 reads it")

    def cmd_takeoff(self, cmd: Origin, p):
        self._check_frame(cmd)
        z = p[6]
        if math.isnan(z):  # no altitude: MIS_TAKEOFF_ALT above home (the controller's)
            self.forward(cmd, wire.CommandRequest(Command.TAKEOFF, False, math.nan))
            return None
        if math.isinf(z):
            raise Refused(M.MAV_RESULT_DENIED, "altitude is infinite")
        amsl = z  # AMSL, whatever COMMAND_INT's frame says (PX4)
        height = amsl - self.ctx.cfg.home.alt
        ceiling = CAPABILITY.limits.max_altitude_m
        here = -float(self.ctx.view.pos_ned()[2]) if self.ctx.view.state is not None else 0.0
        if height <= 0.0 or height < here - 0.1:
            raise Refused(M.MAV_RESULT_DENIED, f"altitude {amsl:.1f} m AMSL is not above the vehicle "
                          f"({self.ctx.cfg.home.alt + max(here, 0.0):.1f} m AMSL; param7 is AMSL, as PX4 reads it)")
        if height > ceiling:
            raise Refused(M.MAV_RESULT_DENIED, f"altitude {height:.1f} m above home, at most {ceiling:g} m")
        self.forward(cmd, wire.CommandRequest(Command.TAKEOFF, False, float(height)))
        return None

    def cmd_land(self, cmd: Origin, p):
        self.forward(cmd, wire.CommandRequest(Command.LAND))
        return None

    def cmd_return_to_launch(self, cmd: Origin, p):
        self.forward(cmd, wire.CommandRequest(Command.RETURN))
        return None

    def cmd_hold(self, cmd: Origin, p):
        self.forward(cmd, wire.CommandRequest(Command.HOLD))
        return None

    def cmd_reposition(self, cmd: Origin, p):
        self._finite_or_nan(p, range(0, 4), "speed, flags or yaw")
        n, e, d = self._position(cmd, p)
        flags = int(p[1]) if math.isfinite(p[1]) and p[1] >= 0 else 0
        speed = p[0] if math.isfinite(p[0]) and p[0] > 0 else math.nan
        yaw = p[3] if math.isfinite(p[3]) else math.nan  # radians, as PX4 and MAVSDK take it (common.xml: deg)
        if not math.isnan(speed) and speed > 100.0:
            raise Refused(M.MAV_RESULT_DENIED, f"ground speed {speed:g} m/s out of range")
        change_mode = float(flags & M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE)
        self.forward(cmd, wire.CommandRequest(Command.REPOSITION, False, speed, yaw, n, e, d, change_mode))
        return None

    def cmd_orbit(self, cmd: Origin, p):
        self._finite_or_nan(p, range(0, 4), "radius, speed, yaw behaviour or orbits")
        n, e, d = self._position(cmd, p)
        radius, speed, yaw_behaviour = p[0], p[1], p[2]
        if math.isfinite(speed) and speed <= 0.0:
            raise Refused(M.MAV_RESULT_DENIED, f"speed {speed:g} m/s must be positive")
        self.forward(cmd, wire.CommandRequest(Command.ORBIT, False, radius, speed, yaw_behaviour, n, e, d))
        return None

    def cmd_guided_enable(self, cmd: Origin, p):
        if not math.isfinite(p[0]):
            raise Refused(M.MAV_RESULT_DENIED, "param1 must be 0 or 1")
        if p[0] > 0.5:
            self.forward(cmd, wire.CommandRequest(Command.SET_MODE, False, float(Mode.OFFBOARD)))
        elif self.ctx.view.mode == Mode.OFFBOARD:
            self.forward(cmd, wire.CommandRequest(Command.HOLD))
        else:
            return M.MAV_RESULT_ACCEPTED
        return None

    def cmd_mission_start(self, cmd: Origin, p):
        first = p[0]
        if not math.isfinite(first) or first < 0:
            first = 0.0
        self.forward(cmd, wire.CommandRequest(Command.MISSION_START, False,
                                              float(self.seq_to_index(int(first)))))
        return None

    def cmd_set_mode(self, cmd: Origin, p):
        base, main, sub = p[0], p[1], p[2]
        if not (math.isfinite(base) and math.isfinite(main)) or not 0 <= base < 256 or not 0 <= main < 256:
            return M.MAV_RESULT_DENIED
        if not int(base) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return M.MAV_RESULT_UNSUPPORTED
        main_i = int(main)
        sub_i = int(sub) if math.isfinite(sub) and 0 <= sub < 256 else 0
        if main_i == modes.MAIN_AUTO and sub_i == 0:
            sub_i = modes.SUB_MISSION  # PX4: AUTO without a sub mode is the mission
        if main_i == modes.MAIN_POSCTL:
            sub_i = 0  # PX4's DO_SET_MODE ignores POSCTL's sub mode: orbit is entered with DO_ORBIT
        req, why = modes.request_for(main_i, sub_i)
        if req is None:
            if why:
                raise Refused(M.MAV_RESULT_TEMPORARILY_REJECTED, why)
            return M.MAV_RESULT_UNSUPPORTED
        self.forward(cmd, req)
        return None

    def cmd_set_mission_current(self, cmd: Origin, p):
        if not math.isfinite(p[0]) or p[0] < 0:
            return M.MAV_RESULT_DENIED
        self.forward(cmd, wire.CommandRequest(Command.SET_MISSION_CURRENT, False,
                                              float(self.seq_to_index(int(p[0])))))
        return None

    def cmd_pause_continue(self, cmd: Origin, p):
        """0: pause where the vehicle is (as DO_REPOSITION with no position); 1: resume the mission."""
        nan = math.nan
        if p[0] == 0.0:
            self.forward(cmd, wire.CommandRequest(Command.REPOSITION, False, nan, nan, nan, nan, nan, 1.0))
        elif p[0] == 1.0:
            self.forward(cmd, wire.CommandRequest(Command.SET_MODE, False, float(Mode.MISSION)))
        else:
            return M.MAV_RESULT_DENIED
        return None

    def cmd_inject_failure(self, cmd: Origin, p):
        """MAV_CMD_INJECT_FAILURE: param1 FAILURE_UNIT, param2 FAILURE_TYPE, param3 instance (0 all), to the
        simulator, which applies it (``SYS_FAILURE_EN`` is its parameter: 0 refuses, DENIED, as PX4)."""
        if not all(math.isfinite(v) and 0.0 <= v < 65536.0 for v in p[0:3]):
            raise Refused(M.MAV_RESULT_DENIED, "unit, type and instance must be whole numbers")
        unit, kind, instance = (int(v + 0.5) for v in p[0:3])  # PX4 rounds them so
        if kind > 255 or instance > 255:
            return M.MAV_RESULT_UNSUPPORTED
        self.forward(cmd, wire.FailureRequest(unit, kind, instance), sim=True)
        return None

    def cmd_set_home(self, cmd: Origin, p):
        self.ctx.statustext(M.MAV_SEVERITY_WARNING, "home is the simulation origin; it cannot be moved")
        return M.MAV_RESULT_DENIED

    # ------------------------------------------------------ answered locally
    def cmd_set_message_interval(self, cmd: Origin, p):
        return self.set_interval(p[0], p[1])

    def cmd_get_message_interval(self, cmd: Origin, p):
        if not math.isfinite(p[0]) or not 0 <= p[0] < 2**24:
            return M.MAV_RESULT_DENIED
        iv = self.get_interval_us(int(p[0]))
        self.ack(cmd, M.MAV_RESULT_ACCEPTED)
        self.ctx.send(self.ctx.mav.message_interval_encode(int(p[0]), 0 if iv is None else iv))
        return None

    def cmd_request_message(self, cmd: Origin, p):
        if not math.isfinite(p[0]) or not 0 <= p[0] < 2**24:
            return M.MAV_RESULT_DENIED
        mid = int(p[0])
        if mid == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self.ack(cmd, M.MAV_RESULT_ACCEPTED)
            self.send_autopilot_version()
        elif mid == MAVLINK_MSG_ID_PROTOCOL_VERSION:
            self.ack(cmd, M.MAV_RESULT_ACCEPTED)
            self.send_protocol_version()
        elif mid == M.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
            return M.MAV_RESULT_DENIED  # needs GET_MESSAGE_INTERVAL's argument
        elif mid in (M.MAVLINK_MSG_ID_PARAM_VALUE,):
            return M.MAV_RESULT_UNSUPPORTED
        elif mid in STREAM_IDS:
            self.ack(cmd, M.MAV_RESULT_ACCEPTED)
            self.ctx.send_stream(STREAM_IDS[mid])
        else:
            return M.MAV_RESULT_UNSUPPORTED
        return None

    def cmd_request_autopilot_capabilities(self, cmd: Origin, p):
        self.ack(cmd, M.MAV_RESULT_ACCEPTED)
        self.send_autopilot_version()
        return None

    def cmd_request_protocol_version(self, cmd: Origin, p):
        self.ack(cmd, M.MAV_RESULT_ACCEPTED)
        self.send_protocol_version()
        return None

    def cmd_get_home_position(self, cmd: Origin, p):
        self.ack(cmd, M.MAV_RESULT_ACCEPTED)
        self.ctx.send_stream("HOME_POSITION")
        return None

    def send_autopilot_version(self) -> None:
        """PX4's release as the flight software; this project's version as middleware and OS (git-less)."""
        cfg = self.ctx.cfg
        uid = (0x5654 << 48) | (cfg.sysid << 8) | cfg.compid  # "VT", system, component
        ours = sw_version(*project_version())
        custom = list(software_hash()[:8])
        self.ctx.send(self.ctx.mav.autopilot_version_encode(
            CAPABILITIES, sw_version(*PX4_VERSION), ours, ours, 0, [0] * 8, custom, [0] * 8, 0, 0, uid))

    def send_protocol_version(self) -> None:
        """MAVLink 2 (version 200, from 100 to 200), no spec or library hash."""
        self.ctx.send(MAVLink_protocol_version_message(200, 100, 200, b"", b""))
