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
  first flyable item); mapped to the controller's item index.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mavlink

from controller.transport import wire
from controller.model.enums import Command, Result
from link import modes
from link.telemetry import BY_ID as STREAM_IDS

if TYPE_CHECKING:
    from link.adapter import Adapter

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


class Ctx:
    """Who sent a command, for its ack."""

    __slots__ = ("command", "sysid", "compid", "frame")

    def __init__(self, command: int, sysid: int, compid: int, frame: int | None) -> None:
        self.command, self.sysid, self.compid, self.frame = command, sysid, compid, frame


class Commands:
    """The command handlers of one adapter."""

    def __init__(self, adapter: "Adapter") -> None:
        self.a = adapter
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
    def handle_command_long(self, m, addr) -> None:
        p = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
        self._dispatch(Ctx(m.command, m.get_srcSystem(), m.get_srcComponent(), None), p)

    def handle_command_int(self, m, addr) -> None:
        # x, y are integers (degE7 in global frames); z is a float.
        p = (m.param1, m.param2, m.param3, m.param4, float(m.x), float(m.y), m.z)
        self._dispatch(Ctx(m.command, m.get_srcSystem(), m.get_srcComponent(), m.frame), p)

    def _dispatch(self, ctx: Ctx, p) -> None:
        key = (ctx.sysid, ctx.compid, ctx.command)
        if key in self._inflight:
            return  # a retransmission: the pending ack answers it
        fn = self._table.get(ctx.command)
        if fn is None:
            self.ack(ctx, M.MAV_RESULT_UNSUPPORTED)
            return
        result = fn(ctx, p)
        if result is not None:
            self.ack(ctx, result)

    def ack(self, ctx: Ctx, result: int) -> None:
        self.a.send(self.a.mav.command_ack_encode(ctx.command, result, 0, 0, ctx.sysid, ctx.compid))

    def forward(self, ctx: Ctx, req: wire.CommandRequest) -> None:
        """Send ``req`` to the controller; ack when it answers."""
        key = (ctx.sysid, ctx.compid, ctx.command)
        if self.a.remote is None:
            self.a.statustext(M.MAV_SEVERITY_ERROR, f"{_cmd_name(ctx.command)}: no controller link")
            self.ack(ctx, M.MAV_RESULT_FAILED)
            return
        self._inflight.add(key)

        def done(payload: bytes | None, err: str) -> None:
            self._inflight.discard(key)
            if payload is None:
                self.a.statustext(M.MAV_SEVERITY_ERROR, f"{_cmd_name(ctx.command)} failed: {err}")
                self.ack(ctx, M.MAV_RESULT_FAILED)
                return
            try:
                rep = wire.Reply.decode(payload)
            except wire.WireError as exc:
                self.a.statustext(M.MAV_SEVERITY_ERROR, f"{_cmd_name(ctx.command)}: bad reply ({exc})")
                self.ack(ctx, M.MAV_RESULT_FAILED)
                return
            if rep.result != Result.ACCEPTED and rep.text:
                self.a.statustext(M.MAV_SEVERITY_WARNING, f"{_cmd_name(ctx.command)}: {rep.text}")
            self.ack(ctx, _RESULT[rep.result])

        self.a.remote.request(req.encode(), done)

    # -------------------------------------------------------------- vehicle
    def cmd_arm_disarm(self, ctx: Ctx, p):
        force = p[1] == FORCE_MAGIC
        if p[0] == 1.0:
            self.forward(ctx, wire.CommandRequest(Command.ARM, force))
        elif p[0] == 0.0:
            self.forward(ctx, wire.CommandRequest(Command.DISARM, force))
        else:
            return M.MAV_RESULT_DENIED
        return None

    def _takeoff_alt(self, ctx: Ctx, z: float) -> tuple[float, int | None]:
        """(altitude above home in m, None) from a takeoff command's z, or (nan, MAV_RESULT) on error."""
        if not math.isfinite(z):
            return math.nan, M.MAV_RESULT_DENIED
        if ctx.frame in (None, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            return z, None
        if ctx.frame in (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT):
            return z - self.a.cfg.home.alt, None
        if ctx.frame == M.MAV_FRAME_LOCAL_NED:
            return -z, None
        return math.nan, M.MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME

    def cmd_takeoff(self, ctx: Ctx, p):
        if math.isnan(p[6]):  # no altitude: --takeoff-alt, or (0) the controller's AP_TKO_ALT
            self.forward(ctx, wire.CommandRequest(Command.TAKEOFF, False, float(self.a.cfg.takeoff_alt)))
            return None
        alt, err = self._takeoff_alt(ctx, p[6])
        if err is not None:
            return err
        if not 0.0 < alt <= self.a.cfg.max_alt:
            self.a.statustext(M.MAV_SEVERITY_WARNING, f"takeoff altitude {alt:.1f} m out of range")
            return M.MAV_RESULT_DENIED
        self.forward(ctx, wire.CommandRequest(Command.TAKEOFF, False, float(alt)))
        return None

    def cmd_land(self, ctx: Ctx, p):
        self.forward(ctx, wire.CommandRequest(Command.LAND))
        return None

    def cmd_hold(self, ctx: Ctx, p):
        self.forward(ctx, wire.CommandRequest(Command.HOLD))
        return None

    def cmd_mission_start(self, ctx: Ctx, p):
        first = p[0]
        if not math.isfinite(first) or first < 0:
            first = 0.0
        self.forward(ctx, wire.CommandRequest(Command.MISSION_START, False,
                                              float(self.a.missions.seq_to_index(int(first)))))
        return None

    @staticmethod
    def _resume_index() -> float:
        return -1.0  # the controller's convention: MISSION_START p1 < 0 resumes at the current item

    def cmd_set_mode(self, ctx: Ctx, p):
        base, main, sub = p[0], p[1], p[2]
        if not (math.isfinite(base) and math.isfinite(main)):
            return M.MAV_RESULT_DENIED
        if not int(base) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return M.MAV_RESULT_UNSUPPORTED
        want = (int(main), int(sub) if math.isfinite(sub) else 0)
        mode = self.a.view.mode
        if modes.unpack(modes.custom_mode(mode)) == want:
            return M.MAV_RESULT_ACCEPTED
        if want == (modes.MAIN_AUTO, modes.SUB_MISSION):
            self.forward(ctx, wire.CommandRequest(Command.MISSION_START, False, self._resume_index()))
        elif want == (modes.MAIN_AUTO, modes.SUB_LOITER):
            self.forward(ctx, wire.CommandRequest(Command.HOLD))
        elif want == (modes.MAIN_AUTO, modes.SUB_LAND):
            self.forward(ctx, wire.CommandRequest(Command.LAND))
        elif want == (modes.MAIN_AUTO, modes.SUB_TAKEOFF):
            self.forward(ctx, wire.CommandRequest(Command.TAKEOFF, False, self.a.cfg.takeoff_alt))
        elif want == (modes.MAIN_AUTO, modes.SUB_READY):
            return M.MAV_RESULT_DENIED  # READY is where a landed vehicle ends up, not a mode to fly in
        else:
            return M.MAV_RESULT_UNSUPPORTED
        return None

    def cmd_set_mission_current(self, ctx: Ctx, p):
        if not math.isfinite(p[0]) or p[0] < 0:
            return M.MAV_RESULT_DENIED
        self.forward(ctx, wire.CommandRequest(Command.SET_MISSION_CURRENT, False,
                                              float(self.a.missions.seq_to_index(int(p[0])))))
        return None

    def cmd_pause_continue(self, ctx: Ctx, p):
        if p[0] == 0.0:
            self.forward(ctx, wire.CommandRequest(Command.HOLD))
        elif p[0] == 1.0:
            self.forward(ctx, wire.CommandRequest(Command.MISSION_START, False, self._resume_index()))
        else:
            return M.MAV_RESULT_DENIED
        return None

    def cmd_set_home(self, ctx: Ctx, p):
        self.a.statustext(M.MAV_SEVERITY_WARNING, "home is the simulation origin; it cannot be moved")
        return M.MAV_RESULT_DENIED

    # ------------------------------------------------------ answered locally
    def cmd_set_message_interval(self, ctx: Ctx, p):
        return self.a.telemetry.set_interval(p[0], p[1])

    def cmd_get_message_interval(self, ctx: Ctx, p):
        if not math.isfinite(p[0]) or not 0 <= p[0] < 2**24:
            return M.MAV_RESULT_DENIED
        iv = self.a.telemetry.get_interval_us(int(p[0]))
        self.ack(ctx, M.MAV_RESULT_ACCEPTED)
        self.a.send(self.a.mav.message_interval_encode(int(p[0]), 0 if iv is None else iv))
        return None

    def cmd_request_message(self, ctx: Ctx, p):
        if not math.isfinite(p[0]) or not 0 <= p[0] < 2**24:
            return M.MAV_RESULT_DENIED
        mid = int(p[0])
        if mid == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self.ack(ctx, M.MAV_RESULT_ACCEPTED)
            self.send_autopilot_version()
        elif mid == M.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
            return M.MAV_RESULT_DENIED  # needs GET_MESSAGE_INTERVAL's argument
        elif mid in (M.MAVLINK_MSG_ID_PARAM_VALUE,):
            return M.MAV_RESULT_UNSUPPORTED
        elif mid in STREAM_IDS:
            self.ack(ctx, M.MAV_RESULT_ACCEPTED)
            self.a.telemetry.send_message_id(mid)
        else:
            return M.MAV_RESULT_UNSUPPORTED
        return None

    def cmd_request_autopilot_capabilities(self, ctx: Ctx, p):
        self.ack(ctx, M.MAV_RESULT_ACCEPTED)
        self.send_autopilot_version()
        return None

    def cmd_get_home_position(self, ctx: Ctx, p):
        self.ack(ctx, M.MAV_RESULT_ACCEPTED)
        self.a.telemetry.send_now("HOME_POSITION")
        return None

    def send_autopilot_version(self) -> None:
        uid = (0x5654 << 48) | (self.a.cfg.sysid << 8) | self.a.cfg.compid  # "VT", system, component
        self.a.send(self.a.mav.autopilot_version_encode(
            CAPABILITIES, SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, uid))
