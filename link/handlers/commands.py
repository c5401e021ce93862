"""COMMAND_LONG and COMMAND_INT: every command gets a COMMAND_ACK.

Vehicle commands go to the controller as :class:`controller.transport.wire.CommandRequest`
(a zenoh query); the ack is sent when its :class:`controller.transport.wire.Reply`
arrives, with the reply's result mapped to a MAV_RESULT. A client that
repeats a command while it is in flight (MAVLink's retransmission with a
higher ``confirmation``) is answered once, by the one ack. Commands the
adapter answers itself (message rates, requests for messages, capabilities,
home) are acked at once. Anything else: MAV_RESULT_UNSUPPORTED.

Conventions:
- ARM_DISARM: param1 1 arm / 0 disarm; param2 21196 forces (the controller
  refuses arming in the air unless forced).
- NAV_TAKEOFF: altitude above home, from param7 (COMMAND_LONG: relative, as
  MAVProxy and ArduPilot send it; COMMAND_INT: z in its frame, absolute
  frames converted with the home altitude). NaN: ``--takeoff-alt``, by
  default 0, which the controller reads as its AP_TKO_ALT parameter.
- DO_SET_MODE: PX4 custom modes (:mod:`link.modes`): AUTO.MISSION (main 4,
  sub 4, what MAVSDK's ``start_mission`` sends) resumes the mission at its
  current item, AUTO.LOITER holds, AUTO.LAND lands, AUTO.TAKEOFF takes off.
- MISSION_START: param1 is the first MAVLink item sequence number (0: the
  first flyable item); mapped to the controller's item index by the mission
  protocol (the ``seq_to_index`` it hands over).
- NAV_TAKEOFF above the capability's ceiling
  (:data:`~controller.autopilot.mission.capability.CAPABILITY` ``.limits.max_altitude_m``)
  is denied here.
"""

from __future__ import annotations

import math
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink

from controller.autopilot.mission.capability import CAPABILITY
from controller.model.enums import Command, Result
from controller.transport import wire
from link import modes
from link.context import Address, LinkContext
from link.streams.messages import BY_ID as STREAM_IDS

__all__ = ["Commands", "FORCE_MAGIC", "CAPABILITIES"]

M = mavlink
FORCE_MAGIC = 21196

CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
SW_VERSION = (0 << 24) | (1 << 16) | (0 << 8) | 255  # 0.1.0, FIRMWARE_VERSION_TYPE_OFFICIAL

_RESULT = {
    Result.ACCEPTED: M.MAV_RESULT_ACCEPTED,
    Result.DENIED: M.MAV_RESULT_DENIED,
    Result.FAILED: M.MAV_RESULT_FAILED,
    Result.UNSUPPORTED: M.MAV_RESULT_UNSUPPORTED,
    Result.INVALID: M.MAV_RESULT_DENIED,
    Result.UNKNOWN: M.MAV_RESULT_DENIED,
    Result.NO_SPACE: M.MAV_RESULT_DENIED,
}


def _cmd_name(cmd: int) -> str:
    e = M.enums["MAV_CMD"].get(cmd)
    return e.name.replace("MAV_CMD_", "") if e is not None else str(cmd)


class Origin:
    """A command as received: which, from whom (for its ack), in which frame (COMMAND_INT)."""

    __slots__ = ("command", "sysid", "compid", "frame")

    def __init__(self, command: int, sysid: int, compid: int, frame: int | None) -> None:
        self.command, self.sysid, self.compid, self.frame = command, sysid, compid, frame


class Commands:
    """COMMAND_LONG and COMMAND_INT handlers.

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
            M.MAV_CMD_MISSION_START: self.cmd_mission_start,
            M.MAV_CMD_DO_SET_MODE: self.cmd_set_mode,
            M.MAV_CMD_DO_SET_MISSION_CURRENT: self.cmd_set_mission_current,
            M.MAV_CMD_DO_PAUSE_CONTINUE: self.cmd_pause_continue,
            M.MAV_CMD_NAV_LOITER_UNLIM: self.cmd_hold,
            M.MAV_CMD_SET_MESSAGE_INTERVAL: self.cmd_set_message_interval,
            M.MAV_CMD_GET_MESSAGE_INTERVAL: self.cmd_get_message_interval,
            M.MAV_CMD_REQUEST_MESSAGE: self.cmd_request_message,
            M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self.cmd_request_autopilot_capabilities,
            M.MAV_CMD_GET_HOME_POSITION: self.cmd_get_home_position,
            M.MAV_CMD_DO_SET_HOME: self.cmd_set_home,
        }

    # -------------------------------------------------------------- handlers
    def handle_command_long(self, m, addr: Address) -> None:
        p = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
        self._dispatch(Origin(m.command, m.get_srcSystem(), m.get_srcComponent(), None), p)

    def handle_command_int(self, m, addr: Address) -> None:
        # x, y are integers (degE7 in global frames); z is a float.
        p = (m.param1, m.param2, m.param3, m.param4, float(m.x), float(m.y), m.z)
        self._dispatch(Origin(m.command, m.get_srcSystem(), m.get_srcComponent(), m.frame), p)

    def _dispatch(self, cmd: Origin, p) -> None:
        key = (cmd.sysid, cmd.compid, cmd.command)
        if key in self._inflight:
            return  # a retransmission: the pending ack answers it
        fn = self._table.get(cmd.command)
        if fn is None:
            self.ack(cmd, M.MAV_RESULT_UNSUPPORTED)
            return
        result = fn(cmd, p)
        if result is not None:
            self.ack(cmd, result)

    def ack(self, cmd: Origin, result: int) -> None:
        self.ctx.send(self.ctx.mav.command_ack_encode(cmd.command, result, 0, 0, cmd.sysid, cmd.compid))

    def forward(self, cmd: Origin, req: wire.CommandRequest) -> None:
        """Send ``req`` to the controller; ack when it answers."""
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
            self.ack(cmd, _RESULT[rep.result])

        self.ctx.remote.request(req.encode(), done)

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

    def _takeoff_alt(self, cmd: Origin, z: float) -> tuple[float, int | None]:
        """(altitude above home in m, None) from a takeoff command's z, or (nan, MAV_RESULT) on error."""
        if not math.isfinite(z):
            return math.nan, M.MAV_RESULT_DENIED
        if cmd.frame in (None, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            return z, None
        if cmd.frame in (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT):
            return z - self.ctx.cfg.home.alt, None
        if cmd.frame == M.MAV_FRAME_LOCAL_NED:
            return -z, None
        return math.nan, M.MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME

    def cmd_takeoff(self, cmd: Origin, p):
        if math.isnan(p[6]):  # no altitude: --takeoff-alt, or (0) the controller's AP_TKO_ALT
            self.forward(cmd, wire.CommandRequest(Command.TAKEOFF, False, float(self.ctx.cfg.takeoff_alt)))
            return None
        alt, err = self._takeoff_alt(cmd, p[6])
        if err is not None:
            return err
        if not 0.0 < alt <= CAPABILITY.limits.max_altitude_m:
            self.ctx.statustext(M.MAV_SEVERITY_WARNING, f"takeoff altitude {alt:.1f} m out of range")
            return M.MAV_RESULT_DENIED
        self.forward(cmd, wire.CommandRequest(Command.TAKEOFF, False, float(alt)))
        return None

    def cmd_land(self, cmd: Origin, p):
        self.forward(cmd, wire.CommandRequest(Command.LAND))
        return None

    def cmd_hold(self, cmd: Origin, p):
        self.forward(cmd, wire.CommandRequest(Command.HOLD))
        return None

    def cmd_mission_start(self, cmd: Origin, p):
        first = p[0]
        if not math.isfinite(first) or first < 0:
            first = 0.0
        self.forward(cmd, wire.CommandRequest(Command.MISSION_START, False,
                                              float(self.seq_to_index(int(first)))))
        return None

    @staticmethod
    def _resume_index() -> float:
        return -1.0  # the controller's convention: MISSION_START p1 < 0 resumes at the current item

    def cmd_set_mode(self, cmd: Origin, p):
        base, main, sub = p[0], p[1], p[2]
        if not (math.isfinite(base) and math.isfinite(main)):
            return M.MAV_RESULT_DENIED
        if not int(base) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return M.MAV_RESULT_UNSUPPORTED
        want = (int(main), int(sub) if math.isfinite(sub) else 0)
        mode = self.ctx.view.mode
        if modes.unpack(modes.custom_mode(mode)) == want:
            return M.MAV_RESULT_ACCEPTED
        if want == (modes.MAIN_AUTO, modes.SUB_MISSION):
            self.forward(cmd, wire.CommandRequest(Command.MISSION_START, False, self._resume_index()))
        elif want == (modes.MAIN_AUTO, modes.SUB_LOITER):
            self.forward(cmd, wire.CommandRequest(Command.HOLD))
        elif want == (modes.MAIN_AUTO, modes.SUB_LAND):
            self.forward(cmd, wire.CommandRequest(Command.LAND))
        elif want == (modes.MAIN_AUTO, modes.SUB_TAKEOFF):
            self.forward(cmd, wire.CommandRequest(Command.TAKEOFF, False, self.ctx.cfg.takeoff_alt))
        elif want == (modes.MAIN_AUTO, modes.SUB_READY):
            return M.MAV_RESULT_DENIED  # READY is where a landed vehicle ends up, not a mode to fly in
        else:
            return M.MAV_RESULT_UNSUPPORTED
        return None

    def cmd_set_mission_current(self, cmd: Origin, p):
        if not math.isfinite(p[0]) or p[0] < 0:
            return M.MAV_RESULT_DENIED
        self.forward(cmd, wire.CommandRequest(Command.SET_MISSION_CURRENT, False,
                                              float(self.seq_to_index(int(p[0])))))
        return None

    def cmd_pause_continue(self, cmd: Origin, p):
        if p[0] == 0.0:
            self.forward(cmd, wire.CommandRequest(Command.HOLD))
        elif p[0] == 1.0:
            self.forward(cmd, wire.CommandRequest(Command.MISSION_START, False, self._resume_index()))
        else:
            return M.MAV_RESULT_DENIED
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

    def cmd_get_home_position(self, cmd: Origin, p):
        self.ack(cmd, M.MAV_RESULT_ACCEPTED)
        self.ctx.send_stream("HOME_POSITION")
        return None

    def send_autopilot_version(self) -> None:
        uid = (0x5654 << 48) | (self.ctx.cfg.sysid << 8) | self.ctx.cfg.compid  # "VT", system, component
        self.ctx.send(self.ctx.mav.autopilot_version_encode(
            CAPABILITIES, SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, uid))
