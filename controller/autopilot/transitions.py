"""PX4's answer to every command in every flight state, as data: the table the commander reads.

PX4's commander turns each command into a *user intention* (a mode) and
accepts it when the mode can run (``UserModeIntention::change``,
``mode_requirements.cpp``): always while disarmed (the mode is shown and flown
once armed; arming then refuses a mode that prevents it), and when armed only
if the mode's requirements hold. What the vehicle then flies is the
navigator's and the flight task's: a takeoff in the air climbs from where the
vehicle is, a go-to from the ground takes off, a hold brakes. This module
writes both down, per :class:`State` and :class:`Ask`, as one :class:`Cell`
each (:data:`TABLE`); :data:`REQUIREMENTS` and :data:`PREVENTS_ARMING` are
PX4's mode requirements; :data:`MODE_ASK` is the ask that sets each mode by
its number (DO_SET_MODE, SET_MODE) and :data:`STATE_OF_MODE` the row each
mode is flown in (a failsafe's and a return's phases aside). The commander
(:mod:`controller.autopilot.commander`) reads them and nothing else decides;
the docs render :func:`markdown`.

A cell's ``result`` is the MAV_RESULT PX4 gives (``TEMPORARILY_REJECTED``
for a mode that cannot start now, as PX4's commander); an accepted cell is
flown as its ``do`` says, a refused one changes nothing and its ``why`` is
said in a STATUSTEXT. A command's own parameters are checked after the cell
accepts it (a NaN where a number is needed is DENIED, nothing changed).

Departures from PX4, one line each, are in the cells' ``why`` (marked
"departure") and in :data:`DEPARTURES`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Mapping

from controller.model.enums import Mode, Result

__all__ = ["State", "Ask", "Do", "Cell", "Need", "TABLE", "REQUIREMENTS", "PREVENTS_ARMING", "DEPARTURES",
           "IN_AIR", "MODE_ASK", "STATE_OF_MODE", "markdown"]


class State(enum.Enum):
    """The table's rows: what the vehicle is doing when a command arrives."""

    DISARMED = "disarmed"
    LANDED = "armed on the ground"
    TAKEOFF = "AUTO.TAKEOFF, climbing"
    HOLD = "AUTO.LOITER (holding or going to a point)"
    MISSION = "AUTO.MISSION"
    RTL_CLIMB = "AUTO.RTL, climbing to RTL_RETURN_ALT"
    RTL_RETURN = "AUTO.RTL, flying back"
    RTL_DESCEND = "AUTO.RTL, descending to RTL_DESCEND_ALT"
    RTL_LAND = "AUTO.RTL, landing"
    LAND = "AUTO.LAND"
    ORBIT = "POSCTL.ORBIT"
    POSCTL = "POSCTL"
    ALTCTL = "ALTCTL"
    OFFBOARD = "OFFBOARD"
    FOLLOW = "AUTO.FOLLOW_TARGET"
    TRACK = "EXTERNAL1 (the scenario's track)"
    FAILSAFE_HOLD = "failsafe: hold"
    FAILSAFE_RTL = "failsafe: return"
    FAILSAFE_LAND = "failsafe: land"
    DESCEND = "failsafe: descend (no position estimate)"


class Ask(enum.Enum):
    """The table's columns: what a ground tool asks for (the MAVLink commands that ask it)."""

    ARM = "arm (COMPONENT_ARM_DISARM 1)"
    FORCE_ARM = "force arm (param2 21196)"
    DISARM = "disarm (COMPONENT_ARM_DISARM 0)"
    FORCE_DISARM = "force disarm (param2 21196)"
    TAKEOFF = "takeoff (NAV_TAKEOFF, mode 4/2)"
    LAND = "land (NAV_LAND, mode 4/6)"
    HOLD = "hold (mode 4/3, NAV_LOITER_UNLIM)"
    PAUSE = "pause (DO_REPOSITION all NaN, DO_PAUSE_CONTINUE 0)"
    GOTO = "go-to (DO_REPOSITION, change-mode flag)"
    GOTO_NO_FLAG = "go-to without the change-mode flag"
    CHANGE_ALTITUDE = "change altitude (DO_REPOSITION altitude only)"
    ORBIT = "orbit (DO_ORBIT)"
    RTL = "return (NAV_RETURN_TO_LAUNCH, mode 4/5)"
    MISSION_START = "mission start (MISSION_START)"
    MISSION = "mission (mode 4/4), resume (DO_PAUSE_CONTINUE 1)"
    SET_CURRENT = "set current item (DO_SET_MISSION_CURRENT)"
    POSCTL = "position mode (mode 3/0)"
    ALTCTL = "altitude mode (mode 2/0)"
    OFFBOARD = "offboard (mode 6/0, NAV_GUIDED_ENABLE 1)"
    FOLLOW = "follow target (mode 4/8)"
    STICKS = "sticks moved (MANUAL_CONTROL beyond COM_RC_STICK_OV)"


class Do(enum.Enum):
    """What an accepted cell does."""

    SWITCH = "switch"  # to ``mode`` now, from the reference in force (no step)
    INTEND = "intend"  # choose ``mode``: shown now, flown once armed (or once the sticks lift off)
    APPLY = "apply"  # the command's parameters to the mode in force
    ARM = "arm"  # PX4's arming checks, then the chosen mode is flown
    DISARM = "disarm"  # on the ground only (PX4: landed or maybe landed)
    KILL = "kill"  # force disarm: motors off wherever the vehicle is
    START = "start"  # arm when disarmed, then the mission from the given item
    NOTHING = "nothing"  # accepted, nothing to change
    REFUSE = "refuse"


class Need(enum.Enum):
    """PX4's mode requirements (``failsafe_flags.mode_req_*``) that this vehicle can lack."""

    POSITION = "a valid position estimate"  # mode_req_local_position / _global_position
    MISSION = "a mission"  # mode_req_mission
    OFFBOARD_SIGNAL = "an offboard setpoint stream (2 Hz or more)"  # mode_req_offboard_signal
    MANUAL_CONTROL = "manual control input (MANUAL_CONTROL)"  # mode_req_manual_control


@dataclass(frozen=True)
class Cell:
    """One (state, ask): PX4's result, what is done, the mode it goes to, and the words said."""

    result: Result
    do: Do
    mode: Mode | None = None
    why: str = ""

    @property
    def accepted(self) -> bool:
        return self.result == Result.ACCEPTED


def _go(mode: Mode, why: str = "") -> Cell:
    return Cell(Result.ACCEPTED, Do.SWITCH, mode, why)


def _intend(mode: Mode, why: str = "") -> Cell:
    return Cell(Result.ACCEPTED, Do.INTEND, mode, why)


def _apply(why: str = "") -> Cell:
    return Cell(Result.ACCEPTED, Do.APPLY, None, why)


def _same(why: str = "") -> Cell:
    return Cell(Result.ACCEPTED, Do.NOTHING, None, why)


def _no(why: str, result: Result = Result.TEMPORARILY_REJECTED) -> Cell:
    return Cell(result, Do.REFUSE, None, why)


#: PX4's mode requirements (``mode_requirements.cpp``, multicopter), for the modes this vehicle has.
REQUIREMENTS: Mapping[Mode, frozenset[Need]] = {
    Mode.TAKEOFF: frozenset({Need.POSITION}),
    Mode.HOLD: frozenset({Need.POSITION}),
    Mode.MISSION: frozenset({Need.POSITION, Need.MISSION}),
    Mode.RTL: frozenset({Need.POSITION}),
    Mode.LAND: frozenset(),  # PX4 always allows LAND; without a position it descends (DESCEND)
    Mode.ORBIT: frozenset({Need.POSITION}),
    Mode.POSITION: frozenset({Need.POSITION, Need.MANUAL_CONTROL}),
    Mode.ALTITUDE: frozenset({Need.MANUAL_CONTROL}),
    Mode.OFFBOARD: frozenset({Need.OFFBOARD_SIGNAL, Need.POSITION}),  # departure: PX4 needs no position here
    Mode.FOLLOW: frozenset({Need.POSITION}),  # PX4: local position and altitude; no target stream
    Mode.TRACK: frozenset(),
    Mode.DISARMED: frozenset(),
    Mode.ARMED: frozenset(),
}

#: Modes PX4 refuses to arm in (``mode_req_prevent_arming``).
PREVENTS_ARMING: frozenset[Mode] = frozenset({Mode.RTL, Mode.LAND, Mode.ORBIT, Mode.FOLLOW})

IN_AIR: frozenset[State] = frozenset(State) - {State.DISARMED, State.LANDED}
_AUTO = frozenset({State.TAKEOFF, State.HOLD, State.MISSION, State.RTL_CLIMB, State.RTL_RETURN, State.RTL_DESCEND,
                   State.RTL_LAND, State.LAND, State.TRACK, State.FAILSAFE_HOLD, State.FAILSAFE_RTL,
                   State.FAILSAFE_LAND, State.FOLLOW})
_RTL = frozenset({State.RTL_CLIMB, State.RTL_RETURN, State.RTL_DESCEND, State.RTL_LAND, State.FAILSAFE_RTL})
_NO_POSITION = "no valid position estimate (PX4's mode requirements)"

#: What each ask does in the air, unless :data:`_EXCEPTIONS` says otherwise.
_IN_AIR: dict[Ask, Cell] = {
    Ask.ARM: _same("already armed"),
    Ask.FORCE_ARM: _same("already armed"),
    Ask.DISARM: _no("Disarming denied: not landed"),
    Ask.FORCE_DISARM: Cell(Result.ACCEPTED, Do.KILL, Mode.DISARMED, "disarmed in the air (forced): motors off"),
    Ask.TAKEOFF: _go(Mode.TAKEOFF, "climbs from here to the takeoff altitude; already higher: holds"),
    Ask.LAND: _go(Mode.LAND, "lands here"),
    Ask.HOLD: _go(Mode.HOLD, "brakes and holds"),
    Ask.PAUSE: _go(Mode.HOLD, "brakes and holds"),
    Ask.GOTO: _go(Mode.HOLD, "flies there from where it is, then holds"),
    Ask.GOTO_NO_FLAG: _no("go-to without the change-mode flag: only taken in Hold (PX4)", Result.UNSUPPORTED),
    Ask.CHANGE_ALTITUDE: _go(Mode.HOLD, "climbs or descends to the altitude, then holds"),
    Ask.ORBIT: _go(Mode.ORBIT, "joins the circle from where it is"),
    Ask.RTL: _go(Mode.RTL, "returns"),
    Ask.MISSION_START: Cell(Result.ACCEPTED, Do.START, Mode.MISSION, "the mission from the item given"),
    Ask.MISSION: _go(Mode.MISSION, "resumes the mission at its current item"),
    Ask.SET_CURRENT: _same("the item is current: the mission resumes there"),
    Ask.POSCTL: _go(Mode.POSITION, "the sticks fly it; centred, it holds"),
    Ask.ALTCTL: _go(Mode.ALTITUDE, "the sticks fly it; centred, it holds its altitude"),
    Ask.OFFBOARD: _go(Mode.OFFBOARD, "flies the setpoint stream"),
    Ask.FOLLOW: _go(Mode.FOLLOW, "follows the target FOLLOW_TARGET streams; none yet: brakes and holds"),
    Ask.STICKS: _go(Mode.POSITION, "the pilot takes over in position mode (COM_RC_OVERRIDE)"),
}

#: What each ask does disarmed on the ground.
_DISARMED: dict[Ask, Cell] = {
    Ask.ARM: Cell(Result.ACCEPTED, Do.ARM, None, "arms (PX4's checks for the mode chosen), then flies that mode"),
    Ask.FORCE_ARM: Cell(Result.ACCEPTED, Do.ARM, None, "arms, skipping the checks"),
    Ask.DISARM: _same("already disarmed"),
    Ask.FORCE_DISARM: _same("already disarmed"),
    Ask.TAKEOFF: _intend(Mode.TAKEOFF, "takes off once armed (QGroundControl's order)"),
    Ask.LAND: _intend(Mode.LAND, "shown; PX4 then refuses to arm in it"),
    Ask.HOLD: _intend(Mode.HOLD, "shown (PX4 rests in Hold)"),
    Ask.PAUSE: _intend(Mode.HOLD, "shown"),
    Ask.GOTO: _intend(Mode.HOLD, "shown; the point is dropped (PX4 takes a reposition only when armed)"),
    Ask.GOTO_NO_FLAG: _no("go-to without the change-mode flag: only taken in Hold (PX4)", Result.UNSUPPORTED),
    Ask.CHANGE_ALTITUDE: _intend(Mode.HOLD, "shown; the altitude is dropped (PX4: only when armed)"),
    Ask.ORBIT: _intend(Mode.ORBIT, "shown; PX4 then refuses to arm in it"),
    Ask.RTL: _intend(Mode.RTL, "shown; PX4 then refuses to arm in it"),
    Ask.MISSION_START: Cell(Result.ACCEPTED, Do.START, Mode.MISSION, "arms and flies the mission (PX4)"),
    Ask.MISSION: _intend(Mode.MISSION, "flies the mission once armed"),
    Ask.SET_CURRENT: _same("the item is current for the next start"),
    Ask.POSCTL: _intend(Mode.POSITION, "once armed, the throttle stick takes off"),
    Ask.ALTCTL: _intend(Mode.ALTITUDE, "once armed, the throttle stick takes off"),
    Ask.OFFBOARD: _intend(Mode.OFFBOARD, "flies the stream once armed"),
    Ask.FOLLOW: _intend(Mode.FOLLOW, "shown; PX4 then refuses to arm in it"),
    Ask.STICKS: _same("nothing to fly"),
}

#: What each ask does armed, idle on the ground.
_LANDED: dict[Ask, Cell] = {
    **_IN_AIR,
    Ask.DISARM: Cell(Result.ACCEPTED, Do.DISARM, Mode.DISARMED, "disarms"),
    Ask.FORCE_DISARM: Cell(Result.ACCEPTED, Do.DISARM, Mode.DISARMED, "disarms"),
    Ask.TAKEOFF: _go(Mode.TAKEOFF, "takes off"),
    Ask.LAND: Cell(Result.ACCEPTED, Do.SWITCH, Mode.ARMED, "already down: disarms after COM_DISARM_LAND"),
    Ask.HOLD: _intend(Mode.HOLD, "stays on the ground in Hold"),
    Ask.PAUSE: _intend(Mode.HOLD, "stays on the ground in Hold"),
    Ask.GOTO: _go(Mode.HOLD, "takes off vertically to the point's altitude, flies there, holds (PX4's takeoff "
                             "on a reposition above)"),
    Ask.CHANGE_ALTITUDE: _go(Mode.HOLD, "takes off vertically to the altitude, holds"),
    Ask.ORBIT: _no("orbit: not flying (take off first; departure: PX4 shows Orbit and climbs only to an orbit "
                   "above)"),
    Ask.RTL: _intend(Mode.RTL, "landed: nothing to return from (PX4)"),
    Ask.MISSION: _go(Mode.MISSION, "flies the mission from its current item"),
    Ask.POSCTL: _intend(Mode.POSITION, "the throttle stick takes off"),
    Ask.ALTCTL: _intend(Mode.ALTITUDE, "the throttle stick takes off"),
    Ask.OFFBOARD: _go(Mode.OFFBOARD, "flies the setpoint stream from the ground"),
    Ask.FOLLOW: _no("follow target: not flying (take off first; departure: PX4 switches and climbs to FLW_TGT_HT "
                    "once a target is known)"),
    Ask.STICKS: _same("nothing to override on the ground"),
}

#: The ask that sets each mode by its number (DO_SET_MODE, SET_MODE); a mode not here is not set that way.
MODE_ASK: Mapping[Mode, Ask] = {
    Mode.TAKEOFF: Ask.TAKEOFF, Mode.HOLD: Ask.HOLD, Mode.MISSION: Ask.MISSION, Mode.RTL: Ask.RTL,
    Mode.LAND: Ask.LAND, Mode.POSITION: Ask.POSCTL, Mode.ALTITUDE: Ask.ALTCTL, Mode.OFFBOARD: Ask.OFFBOARD,
    Mode.FOLLOW: Ask.FOLLOW,
}

#: The row a mode is flown in, in the air (a failsafe's rows and the return's phases are the commander's).
STATE_OF_MODE: Mapping[Mode, State] = {
    Mode.TAKEOFF: State.TAKEOFF, Mode.HOLD: State.HOLD, Mode.MISSION: State.MISSION, Mode.LAND: State.LAND,
    Mode.ORBIT: State.ORBIT, Mode.POSITION: State.POSCTL, Mode.ALTITUDE: State.ALTCTL, Mode.OFFBOARD: State.OFFBOARD,
    Mode.FOLLOW: State.FOLLOW, Mode.TRACK: State.TRACK, Mode.DESCEND: State.DESCEND,
}

#: Where a state differs from its column's usual answer.
_EXCEPTIONS: dict[tuple[State, Ask], Cell] = {
    (State.TAKEOFF, Ask.TAKEOFF): _apply("climbs to the new altitude from where it is"),
    (State.HOLD, Ask.HOLD): _same("already holding"),
    (State.FAILSAFE_HOLD, Ask.HOLD): _same("already holding"),
    (State.HOLD, Ask.GOTO): _apply("flies to the new point from where it is"),
    (State.FAILSAFE_HOLD, Ask.GOTO): _apply("flies to the new point from where it is (takes over from the failsafe)"),
    (State.HOLD, Ask.GOTO_NO_FLAG): _apply("flies there (departure: PX4 acks UNSUPPORTED and flies it in Hold)"),
    (State.FAILSAFE_HOLD, Ask.GOTO_NO_FLAG): _apply("flies there (as in Hold)"),
    (State.HOLD, Ask.CHANGE_ALTITUDE): _apply("climbs or descends to the altitude over the point in force"),
    (State.FAILSAFE_HOLD, Ask.CHANGE_ALTITUDE): _apply("climbs or descends to the altitude"),
    (State.MISSION, Ask.MISSION): _same("already flying the mission"),
    (State.MISSION, Ask.SET_CURRENT): _apply("flies to that item from where it is"),
    (State.LAND, Ask.LAND): _same("already landing"),
    (State.FAILSAFE_LAND, Ask.LAND): _same("already landing"),
    (State.ORBIT, Ask.ORBIT): _apply("changes the orbit from where it is"),
    (State.POSCTL, Ask.POSCTL): _same("already in position mode"),
    (State.ALTCTL, Ask.ALTCTL): _same("already in altitude mode"),
    (State.OFFBOARD, Ask.OFFBOARD): _same("already in offboard"),
    (State.FOLLOW, Ask.FOLLOW): _same("already following"),
    (State.ORBIT, Ask.STICKS): _same("sticks ignored in an orbit (departure: PX4 changes radius and speed)"),
    (State.POSCTL, Ask.STICKS): _same("the sticks fly it"),
    (State.ALTCTL, Ask.STICKS): _same("the sticks fly it"),
    (State.OFFBOARD, Ask.STICKS): _same("ignored (COM_RC_OVERRIDE bit 1 is off, as PX4's default)"),
    **{(s, Ask.RTL): _same("already returning") for s in _RTL},
    (State.RTL_LAND, Ask.LAND): _go(Mode.LAND, "lands here (the landing goes on)"),
    # no position estimate: PX4's mode requirements refuse every mode that needs one
    **{(State.DESCEND, a): _no(_NO_POSITION) for a in (
        Ask.TAKEOFF, Ask.HOLD, Ask.PAUSE, Ask.GOTO, Ask.GOTO_NO_FLAG, Ask.CHANGE_ALTITUDE, Ask.ORBIT, Ask.RTL,
        Ask.MISSION_START, Ask.MISSION, Ask.POSCTL, Ask.OFFBOARD, Ask.FOLLOW)},
    (State.DESCEND, Ask.LAND): _same("descending (LAND needs a position: PX4 descends instead)"),
    (State.DESCEND, Ask.STICKS): _same("no position: no position-mode takeover"),
    (State.DESCEND, Ask.SET_CURRENT): _same("the item is current for the next start"),
}


def _build() -> dict[tuple[State, Ask], Cell]:
    table: dict[tuple[State, Ask], Cell] = {}
    for state in State:
        base = _DISARMED if state == State.DISARMED else _LANDED if state == State.LANDED else _IN_AIR
        for ask in Ask:
            table[state, ask] = _EXCEPTIONS.get((state, ask), base[ask])
    return table


#: The transition table: every (state, ask).
TABLE: Mapping[tuple[State, Ask], Cell] = _build()

#: Where the table departs from PX4, and why (one line each).
DEPARTURES: tuple[str, ...] = tuple(sorted({c.why for c in TABLE.values() if "departure" in c.why}))

_RESULT_NAMES = {Result.ACCEPTED: "ACCEPTED", Result.TEMPORARILY_REJECTED: "TEMPORARILY_REJECTED",
                 Result.UNSUPPORTED: "UNSUPPORTED", Result.DENIED: "DENIED"}


def _cell_text(cell: Cell) -> str:
    if not cell.accepted:
        return f"**{_RESULT_NAMES.get(cell.result, cell.result.name)}**: {cell.why}"
    target = f" → {cell.mode.name}" if cell.mode is not None and cell.do in (Do.SWITCH, Do.INTEND, Do.START) else ""
    return f"{cell.do.value}{target}: {cell.why}" if cell.why else f"{cell.do.value}{target}"


def markdown() -> str:
    """The table as Markdown, one section per state (a row per ask: PX4's result and what is flown)."""
    out = []
    for state in State:
        out.append(f"#### {state.value}\n")
        out.append("| ask | result and what the vehicle does |")
        out.append("| --- | --- |")
        for ask in Ask:
            out.append(f"| {ask.value} | {_cell_text(TABLE[state, ask])} |")
        out.append("")
    need_rows = [f"| {m.name} | {', '.join(sorted(n.value for n in needs)) or 'nothing'} |"
                 for m, needs in REQUIREMENTS.items() if m not in (Mode.DISARMED, Mode.ARMED)]
    out += ["#### Mode requirements (checked while armed; arming checks the mode chosen)\n",
            "| mode | needs |", "| --- | --- |", *need_rows, "",
            f"Arming is refused in: {', '.join(sorted(m.name for m in PREVENTS_ARMING))}.", ""]
    return "\n".join(out)
