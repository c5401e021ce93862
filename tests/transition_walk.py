"""Walk the transition table's cells: bring a vehicle to each state, send each ask, compare with the cell.

Not a test module. A *driver* is the vehicle under test with one small
interface (:class:`Driver`): the autopilot in process (:class:`InProcess`,
the plant and the Autopilot in one loop, asks as ``CommandRequest``) or a
stepped ``sitl.api.Vehicle`` over MAVLink (:class:`OverMavlink`, asks as the
COMMAND_LONG / COMMAND_INT / MANUAL_CONTROL a ground tool sends, answers as
its COMMAND_ACK). :data:`RECIPES` bring a fresh vehicle to a state with the
commands a ground station would send; :func:`check_cell` sends one ask and
says what differs from the table (the answer, the mode flown, the mode
shown). Refused and do-nothing cells change nothing, so one setup serves all
of them (:func:`walk_state`); every cell that changes the state gets a fresh
setup.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from controller.autopilot.transitions import TABLE, Ask, Cell, Do, State
from controller.model.enums import Command, ItemKind, Mode, Result

NAN = math.nan
ALT = 5.0  # m, where the airborne states hover
AWAY = (20.0, 0.0)  # m north, east: where the states that fly out go first
RTL_SETTINGS = {"RTL_RETURN_ALT": 12.0, "RTL_DESCEND_ALT": 8.0}  # short phases to walk


class Driver:
    """What a walk needs of a vehicle (implemented in process and over MAVLink)."""

    def ask(self, ask: Ask) -> Result: ...
    def ask_raw(self, command: Command, force: bool, params) -> Result: ...
    def stick_push(self) -> Result: ...
    def run(self, seconds: float) -> None: ...
    def run_until(self, pred: Callable[[], bool], seconds: float) -> None: ...
    def active(self) -> Mode: ...
    def shown(self) -> Mode: ...
    def state_of(self) -> State: ...
    def param(self, name: str, value: float) -> None: ...
    def upload_mission(self) -> None: ...
    def sticks_alive(self, on: bool) -> None: ...
    def stream_alive(self, on: bool) -> None: ...
    def target_alive(self, on: bool) -> None: ...
    def close(self) -> None: ...


# ---------------------------------------------------------------------------------- asks as commands
def request_of(ask: Ask, here_ne=(0.0, 0.0)) -> tuple[Command, bool, tuple[float, ...]]:
    """The controller request a ground tool's command for ``ask`` becomes: (command, force, p1..p7)."""
    n, e = here_ne
    table = {
        Ask.ARM: (Command.ARM, False, ()),
        Ask.FORCE_ARM: (Command.ARM, True, ()),
        Ask.DISARM: (Command.DISARM, False, ()),
        Ask.FORCE_DISARM: (Command.DISARM, True, ()),
        Ask.TAKEOFF: (Command.TAKEOFF, False, (9.0,)),
        Ask.LAND: (Command.LAND, False, ()),
        Ask.HOLD: (Command.SET_MODE, False, (float(Mode.HOLD),)),
        Ask.PAUSE: (Command.REPOSITION, False, (-1.0, NAN, NAN, NAN, NAN, 1.0)),
        Ask.GOTO: (Command.REPOSITION, False, (-1.0, NAN, n + 8.0, e + 6.0, -6.0, 1.0)),
        Ask.GOTO_NO_FLAG: (Command.REPOSITION, False, (-1.0, NAN, n + 8.0, e + 6.0, -6.0, 0.0)),
        Ask.CHANGE_ALTITUDE: (Command.REPOSITION, False, (-1.0, NAN, NAN, NAN, -7.0, 1.0)),
        Ask.ORBIT: (Command.ORBIT, False, (6.0, 1.5, 0.0, NAN, NAN, NAN)),
        Ask.RTL: (Command.RETURN, False, ()),
        Ask.MISSION_START: (Command.MISSION_START, False, (0.0,)),
        Ask.MISSION: (Command.SET_MODE, False, (float(Mode.MISSION),)),
        Ask.SET_CURRENT: (Command.SET_MISSION_CURRENT, False, (1.0,)),
        Ask.POSCTL: (Command.SET_MODE, False, (float(Mode.POSITION),)),
        Ask.ALTCTL: (Command.SET_MODE, False, (float(Mode.ALTITUDE),)),
        Ask.OFFBOARD: (Command.SET_MODE, False, (float(Mode.OFFBOARD),)),
        Ask.FOLLOW: (Command.SET_MODE, False, (float(Mode.FOLLOW),)),
    }
    return table[ask]


TARGET_NE = (10.0, 0.0)  # m north, east of home: the standing target a follow walk streams (at home's altitude)
MISSION = ((ItemKind.TAKEOFF, (0.0, 0.0, -ALT)), (ItemKind.WAYPOINT, (15.0, 0.0, -ALT)),
           (ItemKind.WAYPOINT, (15.0, 15.0, -ALT)), (ItemKind.WAYPOINT, (0.0, 15.0, -ALT)))


# ---------------------------------------------------------------------------------- how to reach each state
def _airborne(d: Driver) -> None:
    assert d.ask(Ask.ARM) == Result.ACCEPTED
    assert d.ask_raw(Command.TAKEOFF, False, (ALT,)) == Result.ACCEPTED
    d.run_until(lambda: d.active() == Mode.HOLD, 30.0)
    d.run(1.0)


def _out(d: Driver) -> None:
    _airborne(d)
    assert d.ask_raw(Command.REPOSITION, False, (-1.0, NAN, AWAY[0], AWAY[1], -ALT, 1.0)) == Result.ACCEPTED
    d.run(12.0)


def _rtl(phase: str) -> Callable[[Driver], None]:
    def go(d: Driver) -> None:
        for k, v in RTL_SETTINGS.items():
            d.param(k, v)
        _out(d)
        assert d.ask(Ask.RTL) == Result.ACCEPTED
        d.run_until(lambda: d.state_of() == getattr(State, "RTL_" + phase.upper()), 60.0)
        d.run(0.5)
    return go


def _failsafe(action: float) -> Callable[[Driver], None]:
    def go(d: Driver) -> None:
        for k, v in RTL_SETTINGS.items():
            d.param(k, v)
        _out(d)
        assert d.ask(Ask.ORBIT) == Result.ACCEPTED  # the failsafe's mode differs from the one flown
        d.run(1.0)
        d.param("GF_ACTION", action)
        d.param("GF_MAX_HOR_DIST", 10.0)  # already 20 m out: a breach at the next check
        d.run(0.5)
        d.param("GF_MAX_HOR_DIST", 0.0)  # and no second one while the cell is walked
    return go


def _mode(ask: Ask, needs: str = "") -> Callable[[Driver], None]:
    def go(d: Driver) -> None:
        _airborne(d)
        if needs == "sticks":
            d.sticks_alive(True)
        if needs == "stream":
            d.stream_alive(True)
        if needs == "target":
            d.target_alive(True)
        d.run(0.3)
        assert d.ask(ask) == Result.ACCEPTED
        d.run(1.5)
    return go


def _takeoff(d: Driver) -> None:
    assert d.ask(Ask.ARM) == Result.ACCEPTED
    assert d.ask_raw(Command.TAKEOFF, False, (12.0,)) == Result.ACCEPTED
    d.run_until(lambda: d.state_of() == State.TAKEOFF, 10.0)  # lifted off (the land detector)
    d.run(1.0)


def _mission(d: Driver) -> None:
    assert d.ask(Ask.MISSION_START) == Result.ACCEPTED
    d.run(6.0)


def _land(d: Driver) -> None:
    _airborne(d)
    assert d.ask(Ask.LAND) == Result.ACCEPTED
    d.run(1.0)


RECIPES: dict[State, Callable[[Driver], None]] = {
    State.DISARMED: lambda d: None,
    State.LANDED: lambda d: (d.ask(Ask.ARM), None)[1],
    State.TAKEOFF: _takeoff,
    State.HOLD: _airborne,
    State.MISSION: _mission,
    State.RTL_CLIMB: _rtl("climb"),
    State.RTL_RETURN: _rtl("return"),
    State.RTL_DESCEND: _rtl("descend"),
    State.RTL_LAND: _rtl("land"),
    State.LAND: _land,
    State.ORBIT: _mode(Ask.ORBIT),
    State.POSCTL: _mode(Ask.POSCTL, "sticks"),
    State.ALTCTL: _mode(Ask.ALTCTL, "sticks"),
    State.OFFBOARD: _mode(Ask.OFFBOARD, "stream"),
    State.FOLLOW: _mode(Ask.FOLLOW, "target"),
    State.FAILSAFE_HOLD: _failsafe(2.0),
    State.FAILSAFE_RTL: _failsafe(3.0),
    State.FAILSAFE_LAND: _failsafe(5.0),
}


# ---------------------------------------------------------------------------------- one cell
@dataclass(frozen=True)
class Outcome:
    state: State
    ask: Ask
    cell: Cell
    result: Result
    active_before: Mode
    active: Mode
    shown: Mode

    def problems(self) -> list[str]:
        c, out = self.cell, []
        if self.result != c.result:
            out.append(f"answer {self.result.name}, the table says {c.result.name}")
        if not c.accepted or c.do == Do.NOTHING or c.do == Do.APPLY:
            if self.active != self.active_before:
                out.append(f"mode {self.active_before.name} -> {self.active.name}: nothing should change")
        elif c.do in (Do.SWITCH, Do.START):
            want = c.mode
            if self.active != want:
                out.append(f"flies {self.active.name}, the table says {want.name}")
        elif c.do == Do.INTEND:
            if self.shown != c.mode or self.active not in (Mode.DISARMED, Mode.ARMED):
                out.append(f"shows {self.shown.name} flying {self.active.name}, the table says {c.mode.name} "
                           "chosen, idle")
        elif c.do in (Do.DISARM, Do.KILL):
            if self.active != Mode.DISARMED:
                out.append(f"{self.active.name}: not disarmed")
        elif c.do == Do.ARM:
            if self.active == Mode.DISARMED:
                out.append("not armed")
        return [f"{self.state.name} + {self.ask.name}: {p}" for p in out]


def prepare(d: Driver, state: State) -> None:
    """Bring ``d`` (a fresh vehicle) to ``state``; raises when it is not there."""
    d.upload_mission()
    RECIPES[state](d)
    got = d.state_of()
    assert got == state, f"the recipe for {state.name} reached {got.name}"


def check_cell(d: Driver, state: State, ask: Ask) -> Outcome:
    """Send ``ask`` to ``d`` standing in ``state``; what happened."""
    if ask in (Ask.POSCTL, Ask.ALTCTL):
        d.sticks_alive(True)
    if ask == Ask.OFFBOARD:
        d.stream_alive(True)
    before = d.active()
    if ask == Ask.STICKS:
        result = d.stick_push()
    else:
        result = d.ask(ask)
    return Outcome(state, ask, TABLE[state, ask], result, before, d.active(), d.shown())


def changes(cell: Cell) -> bool:
    return cell.accepted and cell.do not in (Do.NOTHING,)


def walk_state(make: Callable[[], Driver], state: State, asks=tuple(Ask)) -> list[Outcome]:
    """Every ask in ``state``: the ones that change nothing on one vehicle, each other on a fresh one."""
    out: list[Outcome] = []
    keep = [a for a in asks if not changes(TABLE[state, a])]
    move = [a for a in asks if changes(TABLE[state, a])]
    if keep:
        d = make()
        try:
            prepare(d, state)
            for a in keep:
                out.append(check_cell(d, state, a))
                assert d.state_of() == state, f"{state.name} + {a.name} left the state"
        finally:
            d.close()
    for a in move:
        d = make()
        try:
            prepare(d, state)
            out.append(check_cell(d, state, a))
        finally:
            d.close()
    return out


# ---------------------------------------------------------------------------------- in process
class InProcess(Driver):
    """The plant and the Autopilot in one loop (``autopilot_sim.Sim``), asks straight to ``handle_command``."""

    def __init__(self) -> None:
        from autopilot_sim import Sim

        self.sim = Sim()
        self.sim.run(0.1)
        self._sticks = self._stream = self._target = False

    @property
    def ap(self):
        return self.sim.ap

    def ask_raw(self, command: Command, force: bool, params) -> Result:
        from controller.transport.wire import CommandRequest

        return self.ap.handle_command(CommandRequest(command, force, *params)).result

    def ask(self, ask: Ask) -> Result:
        x = self.ap.ctx.x
        command, force, params = request_of(ask, (float(x[0]), float(x[1])) if x is not None else (0.0, 0.0))
        return self.ask_raw(command, force, params)

    def stick_push(self) -> Result:
        from controller.transport.wire import ManualControlMsg

        self.ap.handle_setpoint(ManualControlMsg(0.6, 0.0, 0.0, 0.0))
        return Result.ACCEPTED

    def _feed(self) -> None:
        from controller.transport.wire import FollowTargetMsg, ManualControlMsg, OffboardSetpointMsg

        if self._sticks:
            self.ap.handle_setpoint(ManualControlMsg(0.0, 0.0, 0.0, 0.0))
        if self._stream:
            x = self.ap.ctx.x
            self.ap.handle_setpoint(OffboardSetpointMsg(tuple(float(v) for v in x[0:3])))
        if self._target:
            self.ap.handle_setpoint(FollowTargetMsg((*TARGET_NE, 0.0)))

    def run(self, seconds: float) -> None:
        for _ in range(max(1, int(round(seconds / 0.1)))):
            self._feed()
            self.sim.run(min(0.1, seconds))

    def run_until(self, pred, seconds: float) -> None:
        for _ in range(int(round(seconds / 0.1))):
            if pred():
                return
            self.run(0.1)
        assert pred(), "did not happen in time"

    def active(self) -> Mode:
        return self.ap.mode

    def shown(self) -> Mode:
        return self.ap.shown_mode

    def state_of(self) -> State:
        return self.ap.commander.state()

    def param(self, name: str, value: float) -> None:
        from controller.transport.wire import ParamOp, ParamRequest

        r = self.ap.handle_param(ParamRequest(ParamOp.SET, name, value))
        assert r.result == Result.ACCEPTED, r

    def upload_mission(self) -> None:
        from controller.transport.wire import MissionItem, MissionRequest

        items = tuple(MissionItem(kind, i, pos) for i, (kind, pos) in enumerate(MISSION))
        assert self.ap.handle_mission(MissionRequest(1, items)).result == Result.ACCEPTED

    def sticks_alive(self, on: bool) -> None:
        self._sticks = on
        self._feed()

    def stream_alive(self, on: bool) -> None:
        self._stream = on
        self._feed()

    def target_alive(self, on: bool) -> None:
        self._target = on
        self._feed()

    def close(self) -> None:
        pass


def report(outcomes: list[Outcome]) -> list[str]:
    return [p for o in outcomes for p in o.problems()]


def near(a, b, tol: float) -> bool:
    return float(np.linalg.norm(np.asarray(a, float) - np.asarray(b, float))) <= tol


# ---------------------------------------------------------------------------------- over MAVLink, stepped
_MAV_RESULT = {0: Result.ACCEPTED, 1: Result.TEMPORARILY_REJECTED, 2: Result.DENIED, 3: Result.UNSUPPORTED,
               4: Result.FAILED}
_SHOWN = {Mode.TAKEOFF: State.TAKEOFF, Mode.HOLD: State.HOLD, Mode.MISSION: State.MISSION, Mode.LAND: State.LAND,
          Mode.ORBIT: State.ORBIT, Mode.POSITION: State.POSCTL, Mode.ALTITUDE: State.ALTCTL,
          Mode.OFFBOARD: State.OFFBOARD, Mode.FOLLOW: State.FOLLOW, Mode.RTL: State.RTL_CLIMB}
_FAILSAFE_OF = {Mode.HOLD: State.FAILSAFE_HOLD, Mode.RTL: State.FAILSAFE_RTL, Mode.LAND: State.FAILSAFE_LAND}


class OverMavlink(Driver):
    """A stepped ``sitl.api.Vehicle`` (true state), every ask as the MAVLink a ground tool sends, its COMMAND_ACK read.

    The state is read as a ground station reads it (HEARTBEAT mode, armed and
    system status, EXTENDED_SYS_STATE) with the return's phase from the true
    state; the mode flown is the controller's full-rate record's.
    """

    def __init__(self, **vehicle) -> None:
        from link.geodesy import DEFAULT_HOME, Home
        from sitl.api import Vehicle

        self.v = Vehicle(**vehicle)
        self.g = self.v.gcs
        self.m = self.g.mavlink
        self.home = Home(*DEFAULT_HOME)
        self._sticks = self._stream = self._target = False
        self.v.run_for(0.1)

    def _geo(self, n: float, e: float, up: float):
        return self.home.to_geodetic(n, e, -up)

    def ask_raw(self, command: Command, force: bool, params) -> Result:
        m, g = self.m, self.g
        if command == Command.TAKEOFF:
            ack = g.takeoff(params[0])
        elif command == Command.REPOSITION:
            lat, lon, alt = self._geo(params[2], params[3], -params[4])
            ack = g.command_int(m.MAV_CMD_DO_REPOSITION, -1.0, params[5], 0.0, NAN, frame=m.MAV_FRAME_GLOBAL_INT,
                                x=round(lat * 1e7), y=round(lon * 1e7), z=alt)
        else:
            raise ValueError(command)
        return _MAV_RESULT[ack.result]

    def ask(self, ask: Ask) -> Result:
        m, g = self.m, self.g
        st = self.v.state
        n, e, _ = st.pos_ned
        home_amsl = self.home.alt
        if ask in (Ask.ARM, Ask.FORCE_ARM):
            ack = g.arm(force=ask == Ask.FORCE_ARM)
        elif ask in (Ask.DISARM, Ask.FORCE_DISARM):
            ack = g.disarm(force=ask == Ask.FORCE_DISARM)
        elif ask == Ask.TAKEOFF:
            ack = g.takeoff(9.0)
        elif ask == Ask.LAND:
            ack = g.land()
        elif ask == Ask.HOLD:
            ack = g.set_mode(4, 3)
        elif ask == Ask.PAUSE:
            ack = g.command_long(m.MAV_CMD_DO_REPOSITION, -1.0, 1.0, 0.0, NAN, NAN, NAN, NAN)
        elif ask in (Ask.GOTO, Ask.GOTO_NO_FLAG):
            lat, lon, alt = self._geo(n + 8.0, e + 6.0, 6.0)
            ack = g.command_int(m.MAV_CMD_DO_REPOSITION, -1.0, 1.0 if ask == Ask.GOTO else 0.0, 0.0, NAN,
                                frame=m.MAV_FRAME_GLOBAL_INT, x=round(lat * 1e7), y=round(lon * 1e7), z=alt)
        elif ask == Ask.CHANGE_ALTITUDE:
            ack = g.command_long(m.MAV_CMD_DO_REPOSITION, -1.0, 1.0, 0.0, NAN, NAN, NAN, home_amsl + 7.0)
        elif ask == Ask.ORBIT:
            ack = g.command_long(m.MAV_CMD_DO_ORBIT, 6.0, 1.5, 0.0, NAN, NAN, NAN, NAN)
        elif ask == Ask.RTL:
            ack = g.return_to_launch()
        elif ask == Ask.MISSION_START:
            ack = g.start_mission(0, 0)
        elif ask == Ask.MISSION:
            ack = g.set_mode(4, 4)
        elif ask == Ask.SET_CURRENT:
            ack = g.command_long(m.MAV_CMD_DO_SET_MISSION_CURRENT, 2.0)
        elif ask == Ask.POSCTL:
            ack = g.set_mode(3, 0)
        elif ask == Ask.ALTCTL:
            ack = g.set_mode(2, 0)
        elif ask == Ask.OFFBOARD:
            ack = g.set_mode(6, 0)
        elif ask == Ask.FOLLOW:
            ack = g.set_mode(4, 8)
        else:
            raise ValueError(ask)
        assert ack is not None, f"{ask.name}: no COMMAND_ACK"
        return _MAV_RESULT[ack.result]

    def stick_push(self) -> Result:
        self.g.mav.manual_control_send(self.g.target_system, 600, 0, 500, 0, 0)
        self.v.run_for(0.1)
        return Result.ACCEPTED

    def _feed(self) -> None:
        if self._sticks:
            self.g.mav.manual_control_send(self.g.target_system, 0, 0, 500, 0, 0)
        if self._stream:
            n, e, d = (float(v) for v in self.v.state.pos_ned)
            self.g.mav.set_position_target_local_ned_send(0, self.g.target_system, 1, self.m.MAV_FRAME_LOCAL_NED,
                                                          0b110111111000, n, e, d, 0, 0, 0, 0, 0, 0, 0, 0)
        if self._target:
            lat, lon, alt = self._geo(*TARGET_NE, 0.0)
            nan = math.nan
            self.g.mav.follow_target_send(0, 1, round(lat * 1e7), round(lon * 1e7), alt, [0.0, 0.0, 0.0],
                                          [nan] * 3, [1.0, nan, nan, nan], [nan] * 3, [nan] * 3, 0)

    def run(self, seconds: float) -> None:
        if not (self._sticks or self._stream or self._target):
            self.v.run_for(seconds)
            return
        for _ in range(max(1, int(round(seconds / 0.1)))):
            self._feed()
            self.v.run_for(0.1)

    def run_until(self, pred, seconds: float) -> None:
        for _ in range(int(round(seconds / 0.25))):
            if pred():
                return
            self.run(0.25)
        assert pred(), "did not happen in time"

    def active(self) -> Mode:
        rec = self.v.record()
        return Mode(int(rec["mode"][-1]))

    def shown(self) -> Mode:
        return Mode(self.v.status.mode)

    def state_of(self) -> State:
        from controller.model.enums import StatusFlag

        s = self.v.status
        if not s.armed:
            return State.DISARMED
        t = self.v.state
        if t.on_ground or s.mode not in _SHOWN:
            return State.LANDED
        mode = Mode(s.mode)
        if StatusFlag(s.flags) & StatusFlag.FAILSAFE and mode in _FAILSAFE_OF:
            return _FAILSAFE_OF[mode]
        if mode == Mode.RTL:
            alt, vz = t.altitude_m, float(t.vel_ned[2])
            far = math.hypot(t.pos_ned[0], t.pos_ned[1]) > 1.0
            if far and vz < -0.05:
                return State.RTL_CLIMB
            if far:
                return State.RTL_RETURN
            return State.RTL_DESCEND if alt > RTL_SETTINGS["RTL_DESCEND_ALT"] + 0.3 else State.RTL_LAND
        return _SHOWN[mode]

    def param(self, name: str, value: float) -> None:
        v = self.g.param_set(name, value)
        assert v is not None and abs(v.param_value - value) < 1e-6, (name, v)

    def upload_mission(self) -> None:
        self.v.upload_mission(_mission_file(self.home))

    def sticks_alive(self, on: bool) -> None:
        self._sticks = on
        if on:
            self.run(0.2)

    def stream_alive(self, on: bool) -> None:
        self._stream = on
        if on:
            self.run(0.2)

    def target_alive(self, on: bool) -> None:
        self._target = on
        if on:
            self.run(0.2)

    def close(self) -> None:
        self.v.close()


def _mission_file(home):
    """:data:`MISSION` as a ``link.mission.files.Mission`` about ``home``."""
    from pymavlink.dialects.v20 import common as M

    from link.mission.files import parse_waypoints

    cmd = {ItemKind.TAKEOFF: M.MAV_CMD_NAV_TAKEOFF, ItemKind.WAYPOINT: M.MAV_CMD_NAV_WAYPOINT}
    lines = ["QGC WPL 110", f"0\t1\t0\t16\t0\t0\t0\t0\t{home.lat:.8f}\t{home.lon:.8f}\t{home.alt:.3f}\t1"]
    for i, (kind, (n, e, d)) in enumerate(MISSION, start=1):
        lat, lon, _ = home.to_geodetic(n, e, 0.0)
        lines.append(f"{i}\t0\t3\t{cmd[kind]}\t0\t0\t0\tnan\t{lat:.8f}\t{lon:.8f}\t{-d:.3f}\t1")
    return parse_waypoints("\n".join(lines) + "\n")
