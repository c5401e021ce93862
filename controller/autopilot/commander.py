"""The commander: a command in, PX4's answer out, and the mode switch it asks for, read from the table.

As PX4's commander (``Commander::handle_command`` and ``UserModeIntention``):
each :class:`~controller.transport.wire.CommandRequest` becomes an
:class:`~controller.autopilot.transitions.Ask`; the vehicle's
:class:`~controller.autopilot.transitions.State` and the ask pick one cell of
:data:`~controller.autopilot.transitions.TABLE`; a refused cell is answered
with its result and words and changes nothing; an accepted one is done as
its :class:`~controller.autopilot.transitions.Do` says, after PX4's mode
requirements (:data:`~controller.autopilot.transitions.REQUIREMENTS`) and
the command's own parameter checks. The commander keeps the *intention*: the
mode chosen on the ground, shown at once and flown once armed (or, for the
stick modes, once the throttle stick lifts off).

Sticks (MANUAL_CONTROL) are an ask too: moved beyond ``COM_RC_STICK_OV`` in
an autonomous mode, the pilot takes over in position mode
(``COM_RC_OVERRIDE`` bit 0, PX4's default).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from controller.autopilot.modes import REGISTRY
from controller.autopilot.modes.base import ModeError, Touchdown, state_reference
from controller.autopilot.modes.hold import Reposition
from controller.autopilot.modes.mission import MissionStart
from controller.autopilot.modes.offboard import STREAM_PERIOD_S
from controller.autopilot.modes.orbit import OrbitRequest
from controller.autopilot.transitions import (MODE_ASK, PREVENTS_ARMING, REQUIREMENTS, STATE_OF_MODE, TABLE, Ask, Cell,
                                             Do, Need, State)
from controller.autopilot.mission.validate import MissionError
from controller.model.enums import Command, Mode, Result, Severity
from controller.transport.wire import CommandRequest, ManualControlMsg, Reply

if TYPE_CHECKING:
    from controller.autopilot.manager import Autopilot
    from controller.autopilot.modes.base import ModeParams

__all__ = ["Commander", "ask_of", "REFUSAL"]

#: What is said when a mode's requirement does not hold.
REFUSAL = {
    Need.POSITION: "no valid position estimate",
    Need.MISSION: "no mission",
    Need.OFFBOARD_SIGNAL: "offboard: no setpoint stream (send setpoints at 2 Hz or more first)",
    Need.MANUAL_CONTROL: "no manual control input (send MANUAL_CONTROL first)",
}

_RTL_PHASE = {"climb": State.RTL_CLIMB, "return": State.RTL_RETURN, "descend": State.RTL_DESCEND,
              "land": State.RTL_LAND}
_FAILSAFE_STATE = {Mode.HOLD: State.FAILSAFE_HOLD, Mode.RTL: State.FAILSAFE_RTL, Mode.LAND: State.FAILSAFE_LAND}


def ask_of(req: CommandRequest) -> Ask | None:
    """What a command asks for (None: not a vehicle command the table knows)."""
    c = req.command
    if c == Command.ARM:
        return Ask.FORCE_ARM if req.force else Ask.ARM
    if c == Command.DISARM:
        return Ask.FORCE_DISARM if req.force else Ask.DISARM
    if c == Command.REPOSITION:
        if not (math.isfinite(req.p6) and int(req.p6) & 1):
            return Ask.GOTO_NO_FLAG
        n, e, d = req.p3, req.p4, req.p5
        if math.isnan(n) and math.isnan(e):
            return Ask.PAUSE if math.isnan(d) else Ask.CHANGE_ALTITUDE
        return Ask.GOTO
    if c == Command.SET_MODE:
        try:
            return MODE_ASK.get(Mode(int(req.p1))) if math.isfinite(req.p1) else None
        except ValueError:
            return None
    return {Command.TAKEOFF: Ask.TAKEOFF, Command.LAND: Ask.LAND, Command.HOLD: Ask.HOLD,
            Command.MISSION_START: Ask.MISSION_START,
            Command.SET_MISSION_CURRENT: Ask.SET_CURRENT, Command.RETURN: Ask.RTL, Command.ORBIT: Ask.ORBIT}.get(c)


class Commander:
    """Commands and sticks -> PX4's answers and mode switches (module docstring)."""

    def __init__(self, ap: "Autopilot") -> None:
        self.ap = ap
        self.intent: "tuple[Mode, ModeParams] | None" = None  # the mode chosen on the ground, and its parameters

    # ------------------------------------------------------------------ the row
    def state(self) -> State:
        """The vehicle's row of the table now."""
        ap = self.ap
        a = ap.active_mode
        if a.mode == Mode.DISARMED:
            return State.DISARMED
        if not a.flying or (ap.land.landed and a.mode != Mode.TRACK):
            return State.LANDED
        if a.failsafe and a.mode in _FAILSAFE_STATE:
            return _FAILSAFE_STATE[a.mode]
        if a.mode == Mode.RTL:
            return _RTL_PHASE[a.phase(ap.ctx.t)]
        return STATE_OF_MODE.get(a.mode, State.HOLD)

    def cell(self, ask: Ask) -> Cell:
        return TABLE[self.state(), ask]

    @property
    def shown(self) -> Mode:
        """The mode the ground sees: the one flown, or on the ground the one chosen."""
        a = self.ap.active_mode
        if self.intent is not None and not a.flying:
            return self.intent[0]
        return a.mode

    # ------------------------------------------------------------------ commands
    def handle(self, req: CommandRequest) -> Reply:
        ask = ask_of(req)
        if ask is None:
            if req.command == Command.SET_MODE:
                return Reply(Result.UNSUPPORTED, f"mode {req.p1:g} cannot be set this way")
            return Reply(Result.UNSUPPORTED, f"{req.command.name} not handled")
        cell = self.cell(ask)
        if not cell.accepted:
            return Reply(cell.result, cell.why)
        if req.command == Command.SET_MODE:  # a mode by its number carries no parameters of the mode's command
            nan = math.nan
            req = CommandRequest(req.command, False, nan, nan, nan, nan, nan, nan, nan)
        return self._do(cell, ask, req)

    def _do(self, cell: Cell, ask: Ask, req: CommandRequest) -> Reply:
        ap, ctx = self.ap, self.ap.ctx
        if cell.do == Do.NOTHING:
            if ask == Ask.SET_CURRENT:
                return self._set_current(req, fly=False)
            return Reply(Result.ACCEPTED, cell.why)
        if cell.do == Do.ARM:
            return self.arm(force=ask == Ask.FORCE_ARM)
        if cell.do in (Do.DISARM, Do.KILL):
            said = (Severity.WARNING, "disarmed in the air (forced)") if cell.do == Do.KILL else (Severity.INFO,
                                                                                                   "disarmed")
            ap.switch(Mode.DISARMED, then=said)
            return Reply(Result.ACCEPTED)
        if cell.do == Do.START:
            return self._mission_start(req)
        if cell.do == Do.APPLY:
            if ask == Ask.SET_CURRENT:
                return self._set_current(req, fly=True)
            params = self._params(ask, req)
            if isinstance(params, Reposition):  # a new go-to from the reference in force, checked against the fence
                ap.switch(ap.active_mode.mode, params, check_fence=True)
                return Reply(Result.ACCEPTED, cell.why)
            ap.active_mode.apply(ctx.t, ap.current_ref(), params)
            return Reply(Result.ACCEPTED, cell.why)
        mode = cell.mode
        if cell.do == Do.INTEND:
            params = self._params(ask, req) if ask in (Ask.TAKEOFF,) else None
            return self._intend(mode, params)
        # SWITCH
        if mode == Mode.ARMED:  # already down: as after a touchdown
            ap.switch(Mode.ARMED, Touchdown(ctx.t), why="landed")
            return Reply(Result.ACCEPTED, cell.why)
        missing = self.missing(mode)
        if missing is not None:
            return Reply(Result.TEMPORARILY_REJECTED, REFUSAL[missing])
        params = self._params(ask, req)
        if mode == Mode.MISSION:
            return self._fly_mission(self._current_index(), restart=True)
        ap.switch(mode, params, check_fence=mode in (Mode.HOLD, Mode.ORBIT))
        self.intent = None
        return Reply(Result.ACCEPTED, cell.why)

    def _params(self, ask: Ask, req: CommandRequest):
        ctx = self.ap.ctx
        if ask == Ask.TAKEOFF:
            return REGISTRY[Mode.TAKEOFF](ctx).check(req.p1)
        if ask in (Ask.GOTO, Ask.GOTO_NO_FLAG, Ask.CHANGE_ALTITUDE):
            return Reposition((req.p3, req.p4, req.p5), req.p1 if req.p1 > 0 else math.nan, req.p2,
                              from_ground=self.ap.land.landed)
        if ask == Ask.ORBIT:
            return OrbitRequest(req.p1, req.p2, req.p3, (req.p4, req.p5), req.p6)
        return None

    # ------------------------------------------------------------------ requirements
    def missing(self, mode: Mode) -> Need | None:
        """The first of ``mode``'s requirements that does not hold now (PX4's ``canRun``), or None."""
        ctx = self.ap.ctx
        for need in sorted(REQUIREMENTS.get(mode, ()), key=lambda n: n.name):
            if need == Need.POSITION and not ctx.position_valid:
                return need
            if need == Need.MISSION and (ctx.progress.mission is None or not ctx.progress.mission.items):
                return need
            if need == Need.OFFBOARD_SIGNAL and not (ctx.offboard is not None
                                                     and ctx.offboard.fresh(ctx.t, STREAM_PERIOD_S)):
                return need
            if need == Need.MANUAL_CONTROL and not ctx.sticks_fresh():
                return need
        return None

    # ------------------------------------------------------------------ arming
    def arm(self, force: bool = False) -> Reply:
        """PX4's arming: the checks for the mode chosen (skipped when forced), then that mode is flown."""
        ap, ctx = self.ap, self.ap.ctx
        if ctx.x is None and not force:
            return Reply(Result.DENIED, "no vehicle state yet")
        if ctx.in_air:
            if not force:
                return Reply(Result.DENIED, "in the air: arming refused (force to override)")
            ap.event(Severity.WARNING, "armed in the air (forced)")
            ap.switch(Mode.HOLD, reset=True, ref=state_reference(ctx.x, moving=True))
            self.intent = None
            return Reply(Result.ACCEPTED, "armed in the air: holding")
        mode = self.intent[0] if self.intent is not None else Mode.HOLD
        if not force:
            if mode in PREVENTS_ARMING:
                return Reply(Result.TEMPORARILY_REJECTED, f"Arming denied: not in {mode.name} (choose Hold, "
                             "Takeoff, Mission, Position or Offboard first)")
            missing = self.missing(mode)
            if missing is not None:
                return Reply(Result.TEMPORARILY_REJECTED, f"Arming denied: {REFUSAL[missing]}")
        intent = self.intent
        ap.land.on_arm()
        ap.switch(Mode.ARMED, None, then=(Severity.INFO, "armed"))
        self.intent = intent
        if intent is None:
            return Reply(Result.ACCEPTED)
        return self._fly_intent(*intent)

    def _fly_intent(self, mode: Mode, params: "ModeParams") -> Reply:
        """Armed on the ground in a mode chosen before: TAKEOFF and MISSION start, OFFBOARD takes the stream;
        HOLD waits on the ground, the stick modes wait for the throttle stick (PX4 does the same)."""
        try:
            if mode == Mode.TAKEOFF:
                self.ap.switch(Mode.TAKEOFF, params)
                self.intent = None
            elif mode == Mode.MISSION:
                reply = self._fly_mission(self._current_index(), restart=True)
                if reply.result != Result.ACCEPTED:
                    self.intent = None
                    self.ap.event(Severity.WARNING, f"mission cannot start: {reply.text}")
                return Reply(Result.ACCEPTED, "armed: " + reply.text)
            elif mode == Mode.OFFBOARD:
                self.ap.switch(Mode.OFFBOARD)
                self.intent = None
        except (ModeError, MissionError) as exc:
            self.intent = None
            self.ap.event(Severity.WARNING, f"{mode.name} cannot start: {exc.text}")
            return Reply(Result.ACCEPTED, f"armed; {mode.name} cannot start ({exc.text})")
        return Reply(Result.ACCEPTED, f"armed: {mode.name}")

    def _intend(self, mode: Mode, params: "ModeParams" = None) -> Reply:
        """Choose ``mode`` on the ground: shown at once, flown once armed (module docstring)."""
        ap = self.ap
        if ap.active_mode.flying:  # still on the ground in a flying mode (lift-off not yet): idle again
            ap.switch(Mode.ARMED, None, why="on the ground")
        if self.intent is None or self.intent[0] != mode:
            armed = ap.active_mode.mode != Mode.DISARMED
            ap.event(Severity.INFO, f"mode {mode.name}" + ("" if armed else ": starts when armed"))
        self.intent = (mode, params)
        return Reply(Result.ACCEPTED, f"{mode.name} once armed" if ap.active_mode.mode == Mode.DISARMED else
                     f"{mode.name} on the ground")

    # ------------------------------------------------------------------ missions
    def _current_index(self) -> int:
        p = self.ap.ctx.progress
        m = p.mission
        n = len(m.items) if m is not None else 0
        return min(max(p.current, 0), n - 1) if n else 0

    def _mission_index(self, req: CommandRequest) -> int:
        """Item ``p1`` of the mission held; for MISSION_START, ``p1 < 0`` (or NaN) is the current item."""
        m = self.ap.ctx.progress.mission
        if m is None or not m.items:
            raise ModeError(Result.DENIED, "no mission")
        starting = req.command == Command.MISSION_START
        if starting and not (math.isfinite(req.p1) and req.p1 >= 0):
            return self._current_index()
        if not math.isfinite(req.p1):
            raise ModeError(Result.INVALID, f"no item {req.p1:g}")
        idx = int(req.p1)
        if not 0 <= idx < len(m.items):
            raise ModeError(Result.INVALID, f"no item {req.p1:g} in a mission of {len(m.items)}")
        return idx

    def _mission_start(self, req: CommandRequest) -> Reply:
        """MISSION_START (PX4): the mission from item ``p1``, arming first when disarmed."""
        ap = self.ap
        idx = self._mission_index(req)
        if ap.ctx.x is None:
            return Reply(Result.DENIED, "no vehicle state yet")
        missing = self.missing(Mode.MISSION)
        if missing is not None:
            return Reply(Result.TEMPORARILY_REJECTED, REFUSAL[missing])
        if ap.active_mode.mode == Mode.DISARMED:
            self.intent = (Mode.MISSION, None)
            ap.land.on_arm()
            ap.switch(Mode.ARMED, None, then=(Severity.INFO, "armed"))
        return self._fly_mission(idx, restart=True)

    def _fly_mission(self, idx: int, restart: bool) -> Reply:
        ap = self.ap
        m = ap.ctx.progress.mission
        if m is None or not m.items:
            return Reply(Result.DENIED, "no mission")
        ap.switch(Mode.MISSION, MissionStart(idx, on_ground=ap.land.landed, restart=restart), check_fence=True)
        self.intent = None
        return Reply(Result.ACCEPTED, f"mission from item {idx} (seq {m.items[idx].seq})")

    def _set_current(self, req: CommandRequest, fly: bool) -> Reply:
        ap = self.ap
        idx = self._mission_index(req)
        if not fly:
            ap.ctx.progress.current = idx
            return Reply(Result.ACCEPTED, f"current item {idx} (seq {ap.ctx.progress.mission.items[idx].seq})")
        ap.active_mode.apply(ap.ctx.t, ap.current_ref(), MissionStart(idx, on_ground=False, restart=False))
        return Reply(Result.ACCEPTED, f"mission from item {idx}")

    # ------------------------------------------------------------------ sticks
    def sticks(self, msg: ManualControlMsg) -> None:
        """Sticks moved: the pilot takes over (COM_RC_OVERRIDE), or lifts off in a stick mode chosen on the ground."""
        ap, s = self.ap, self.ap.ctx.settings
        deflection = max(abs(msg.x), abs(msg.y), abs(msg.z), abs(msg.r))
        state = self.state()
        if state == State.LANDED and self.intent is not None and self.intent[0] in (Mode.POSITION, Mode.ALTITUDE):
            if msg.z > s.stick_deadzone and ap.active_mode.mode == Mode.ARMED:
                mode = self.intent[0]
                try:
                    ap.switch(mode, None)
                    self.intent = None
                    ap.event(Severity.INFO, f"{mode.name}: taking off on the throttle stick")
                except ModeError as exc:
                    ap.event(Severity.WARNING, f"{mode.name} cannot start: {exc.text}")
            return
        if not (int(s.rc_override) & 1) or deflection <= s.stick_override / 100.0:
            return
        cell = TABLE[state, Ask.STICKS]
        if not cell.accepted or cell.do != Do.SWITCH:
            return
        try:
            ap.switch(cell.mode, None, why="sticks moved")
            ap.event(Severity.WARNING, "pilot took over position control using sticks")
        except ModeError as exc:
            ap.event(Severity.WARNING, f"stick takeover refused: {exc.text}")
