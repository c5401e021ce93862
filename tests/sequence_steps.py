"""The commands of a generated command sequence, each as the pymavlink lines a user would write to send it.

Not a test module (``tests/command_sequences.py`` generates sequences of these,
``tests/sequence_driver.py`` flies them). A :class:`Step` is one thing a ground
tool does (a command, a mode change, an upload, a stream of setpoints or
sticks) with its parameters, and the simulated seconds waited after it.
:func:`code` renders it as Python on a :class:`link.gcs.GroundStation` ``g`` of
a stepped :class:`sitl.api.Vehicle` ``v``; the driver executes exactly those
lines, so the script printed for a failure (:func:`script_body`) is what
failed. The names the lines use: ``g``, ``v``, ``M`` (pymavlink's common
dialect), ``nan``, ``HOME_AMSL`` (home's altitude, m), ``ACK_S`` (how long a
command waits for its one COMMAND_ACK), ``Item`` (:class:`link.mission.item.Item`),
``run(v, seconds)`` (advance the stepped clock, checking as it goes) and
``settle()`` (a short wall-clock pause after an unacknowledged stream message,
so it reaches the controller before the clock moves).

What each step sends is what QGroundControl, MAVSDK or MAVProxy send for
the same action on PX4 (``/work``'s notes on the ground tools, and
``tests/test_qgc_replay.py``): takeoff's param7 AMSL, DO_REPOSITION's three
forms (go to, change altitude, pause), DO_ORBIT long and int, DO_SET_MODE
and the SET_MODE message, MISSION_START, MISSION_SET_CURRENT, PARAM_SET of
the parameters MAVSDK's ``set_*`` calls set, SET_POSITION_TARGET_LOCAL_NED
and MANUAL_CONTROL streams.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from link.geodesy import DEFAULT_HOME, Home

__all__ = ["Step", "S", "code", "KINDS", "POSITION_ONLY", "VELOCITY_ONLY", "OFFBOARD_HZ", "STICKS_HZ",
           "ITEM_KINDS", "geodetic_of", "item_code"]

HOME = Home(*DEFAULT_HOME)
INT_UNSET = 2**31 - 1  # COMMAND_INT x / y: not given
FORCE = 21196  # COMPONENT_ARM_DISARM param2: whatever the vehicle thinks
#: SET_POSITION_TARGET_LOCAL_NED type masks as MAVSDK's set_position_ned / set_velocity_ned send them.
POSITION_ONLY = 0b0000_1101_1111_1000  # velocity, acceleration, yaw rate ignored; yaw given
VELOCITY_ONLY = 0b0000_1101_1100_0111  # position, acceleration, yaw, yaw rate ignored
OFFBOARD_HZ = 4.0  # Hz of simulated time: setpoints streamed (PX4 wants 2 Hz at least)
STICKS_HZ = 5.0  # Hz of simulated time: MANUAL_CONTROL (COM_RC_LOSS_T is 0.5 s)
#: Mission item kinds a generated mission holds (MAV_CMD names without the prefix).
ITEM_KINDS = ("WAYPOINT", "TAKEOFF", "LOITER_TIME", "LOITER_TURNS", "LAND", "RETURN_TO_LAUNCH",
              "DO_CHANGE_SPEED", "DELAY")


@dataclass(frozen=True)
class Step:
    """One thing a ground tool does (``kind`` with ``args``), then ``wait_s`` simulated seconds of waiting."""

    kind: str
    wait_s: float
    args: tuple[tuple[str, object], ...] = ()

    @property
    def a(self) -> dict:
        return dict(self.args)

    def __repr__(self) -> str:  # as the regression list writes it: S("goto", 12.0, n=-190.0, ...)
        inner = "".join(f", {k}={_lit(v)}" for k, v in self.args)
        return f"S({self.kind!r}, {_lit(self.wait_s)}{inner})"


def S(kind: str, wait_s: float = 0.0, **args) -> Step:
    """A :class:`Step` (the regression list's spelling)."""
    if kind not in KINDS:
        raise ValueError(f"step kind {kind!r}: one of {', '.join(KINDS)}")
    return Step(kind, float(wait_s), tuple(args.items()))


def _lit(v) -> str:
    """A Python literal for ``v`` (NaN as ``nan``, tuples and lists as they are)."""
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    if isinstance(v, tuple):
        return "(" + ", ".join(_lit(x) for x in v) + ("," if len(v) == 1 else "") + ")"
    if isinstance(v, list):
        return "[" + ", ".join(_lit(x) for x in v) + "]"
    return repr(v)


def _f(v: float) -> str:
    return "nan" if isinstance(v, float) and math.isnan(v) else f"{v:g}" if isinstance(v, float) else repr(v)


def geodetic_of(north: float, east: float) -> tuple[float, float]:
    """Latitude and longitude (deg) of a point ``north``, ``east`` m from home."""
    lat, lon, _ = HOME.to_geodetic(north, east, 0.0)
    return lat, lon


def _amsl(up: float) -> str:
    return "nan" if math.isnan(up) else f"HOME_AMSL + {up:g}"


def _where(north: float, east: float, up: float = math.nan) -> str:
    if math.isnan(north):
        return "here" + ("" if math.isnan(up) else f", {up:g} m up")
    return f"{north:g} m north, {east:g} m east" + ("" if math.isnan(up) else f", {up:g} m up")


def _long(cmd: str, *params, comment: str = "") -> list[str]:
    ps = ", ".join(params)
    return [f"ack = g.command_long(M.MAV_CMD_{cmd}, {ps}, tries=1, timeout=ACK_S)" + (f"  # {comment}" if comment else "")]


def _int(cmd: str, p1, p2, p3, p4, frame: str, x: str, y: str, z: str, comment: str = "") -> list[str]:
    return [f"ack = g.command_int(M.MAV_CMD_{cmd}, {p1}, {p2}, {p3}, {p4}, frame=M.MAV_FRAME_{frame},",
            f"                    x={x}, y={y}, z={z}, tries=1, timeout=ACK_S)" + (f"  # {comment}" if comment else "")]


def _set_mode(main: int, sub: int, message: bool) -> list[str]:
    if message:  # QGroundControl's way: the SET_MODE message, acked (as PX4 acks it) as DO_SET_MODE
        return [f"g.set_mode_message({main}, {sub})",
                "ack = g.wait('COMMAND_ACK', ACK_S, lambda a: a.command == M.MAV_CMD_DO_SET_MODE)"]
    return _long("DO_SET_MODE", "129", str(main), str(sub))  # MAVSDK: base 129 (custom mode, safety armed)


# ---------------------------------------------------------------------------- the kinds
def _arm(a):
    return _long("COMPONENT_ARM_DISARM", "1", "0")


def _disarm(a):
    return _long("COMPONENT_ARM_DISARM", "0", str(FORCE) if a.get("force") else "0",
                 comment="forced: motors off wherever the vehicle is" if a.get("force") else "")


def _takeoff(a):
    alt = a["alt"]
    if math.isnan(alt):  # MAVSDK's action.takeoff(): everything NaN, MIS_TAKEOFF_ALT
        return _long("NAV_TAKEOFF", "nan", "nan", "nan", "nan", "nan", "nan", "nan")
    return _long("NAV_TAKEOFF", "-1", "0", "0", "nan", "nan", "nan", _amsl(alt),  # QGC: AMSL
                 comment=f"{alt:g} m above home, param7 AMSL as PX4 reads it")


def _land(a):
    return _long("NAV_LAND", "0", "0", "0", "nan", "nan", "nan", "nan")


def _set_mode_step(a):
    return _set_mode(a["main"], a["sub"], a["message"])


def _pause(a):
    form = a["form"]
    if form == "reposition":  # QGC's Pause: DO_REPOSITION, everything NaN, change-mode flag
        return _long("DO_REPOSITION", "-1", "1", "0", "nan", "nan", "nan", "nan", comment="pause: hold here")
    return _long("DO_PAUSE_CONTINUE", "0" if form == "pause" else "1", comment=form)


def _goto(a):
    n, e, up = a["n"], a["e"], a["up"]
    speed, yaw, flags, form = a["speed"], a["yaw"], a["flags"], a["form"]
    lat, lon = geodetic_of(n, e)
    where = _where(n, e, up)
    if form == "long":
        return _long("DO_REPOSITION", _f(speed), str(flags), "0", _f(yaw), f"{lat!r}", f"{lon!r}", _amsl(up),
                     comment=where)
    frame = {"int": "GLOBAL_INT", "int_qgc": "GLOBAL"}[form]
    return _int("DO_REPOSITION", _f(speed), flags, 0, _f(yaw), frame, str(round(lat * 1e7)), str(round(lon * 1e7)),
                _amsl(up), comment=where)


def _change_alt(a):
    up = a["up"]
    if a["form"] == "long":  # QGC's Change Altitude: param7 alone
        return _long("DO_REPOSITION", "-1", "1", "0", "nan", "nan", "nan", _amsl(up), comment=f"to {up:g} m up")
    return _int("DO_REPOSITION", -1, 1, 0, "nan", "GLOBAL_INT", str(INT_UNSET), str(INT_UNSET), _amsl(up),
                comment=f"to {up:g} m up, latitude and longitude not given")


def _orbit(a):
    r, speed, yb, n, e, up = a["radius"], a["speed"], a["yaw_behaviour"], a["n"], a["e"], a["up"]
    where = _where(n, e, up) + f", radius {r:g} m"
    if a["form"] == "long":
        lat, lon = geodetic_of(n, e) if not math.isnan(n) else (math.nan, math.nan)
        return _long("DO_ORBIT", _f(r), _f(speed), str(yb), "nan", _f(lat) if math.isnan(lat) else repr(lat),
                     _f(lon) if math.isnan(lon) else repr(lon), _amsl(up), comment=where)
    if math.isnan(n):
        x = y = str(INT_UNSET)
    else:
        lat, lon = geodetic_of(n, e)
        x, y = str(round(lat * 1e7)), str(round(lon * 1e7))
    return _int("DO_ORBIT", _f(r), _f(speed), yb, "nan", "GLOBAL_INT", x, y, _amsl(up), comment=where)


def _rtl(a):
    return _long("NAV_RETURN_TO_LAUNCH", "0")


def item_code(item: tuple) -> str:
    """One mission item ``(kind, north, east, up, p1, p2)`` as an :class:`~link.mission.item.Item` literal."""
    kind, n, e, up, p1, p2 = item
    rel = "M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT"
    lat, lon = geodetic_of(n, e)
    pos = f"{lat!r}, {lon!r}, {up:g}"
    if kind == "WAYPOINT":
        return f"Item(M.MAV_CMD_NAV_WAYPOINT, {rel}, ({p1:g}, 0, 0, nan), {pos})"
    if kind == "TAKEOFF":
        return f"Item(M.MAV_CMD_NAV_TAKEOFF, {rel}, (0, 0, 0, nan), {pos})"
    if kind == "LOITER_TIME":
        return f"Item(M.MAV_CMD_NAV_LOITER_TIME, {rel}, ({p1:g}, 0, 0, nan), {pos})"
    if kind == "LOITER_TURNS":
        return f"Item(M.MAV_CMD_NAV_LOITER_TURNS, {rel}, ({p1:g}, 0, {p2:g}, nan), {pos})"
    if kind == "LAND":
        return f"Item(M.MAV_CMD_NAV_LAND, {rel}, (0, 0, 0, nan), {lat!r}, {lon!r}, 0)"
    if kind == "RETURN_TO_LAUNCH":
        return "Item(M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_FRAME_MISSION, (0, 0, 0, 0), 0, 0, 0)"
    if kind == "DO_CHANGE_SPEED":
        return f"Item(M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_FRAME_MISSION, (1, {p1:g}, -1, 0), 0, 0, 0)"
    if kind == "DELAY":
        return f"Item(M.MAV_CMD_NAV_DELAY, M.MAV_FRAME_MISSION, ({p1:g}, -1, -1, -1), 0, 0, 0)"
    raise ValueError(f"mission item kind {kind!r}")


def _upload(a):
    items = a["items"]
    lines = ["ack = g.upload(["]
    lines += [f"    {item_code(it)}," for it in items]
    lines += ["])  # the MISSION_ACK (MAV_MISSION_ACCEPTED: 0)"]
    return lines


def _mission_start(a):
    return _long("MISSION_START", str(a["first"]), "0")


def _set_current(a):
    if a["form"] == "message":  # MISSION_SET_CURRENT, answered by MISSION_CURRENT (no COMMAND_ACK)
        return [f"cur = g.set_current({a['seq']}, timeout=2.0, retries=0)"]
    return _long("DO_SET_MISSION_CURRENT", str(a["seq"]), "0")


def _param(a):
    return [f"pv = g.param_set({a['name']!r}, {a['value']:g})"]


def _offboard(a):
    n_sp = max(2, round(a["duration"] * OFFBOARD_HZ))
    if a["setpoint"] == "position":
        n, e, up, yaw = a["n"], a["e"], a["up"], a["yaw"]
        send = (f"    g.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, {POSITION_ONLY},"
                f" {n:g}, {e:g}, {-up:g}, 0, 0, 0, 0, 0, 0, {_f(yaw)}, 0)")
        what = f"position setpoints: {_where(n, e, up)}"
    else:
        vn, ve, vd = a["vn"], a["ve"], a["vd"]
        send = (f"    g.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, {VELOCITY_ONLY},"
                f" 0, 0, 0, {vn:g}, {ve:g}, {vd:g}, 0, 0, 0, 0, 0)")
        what = f"velocity setpoints: {vn:g}, {ve:g}, {vd:g} m/s north, east, down"
    lines = [f"for k in range({n_sp}):  # {what}, {OFFBOARD_HZ:g} Hz for {n_sp / OFFBOARD_HZ:g} s",
             send, "    settle()", "    if k == 1:  # setpoints streaming first, as PX4 wants"]
    lines += ["        " + ln for ln in _set_mode(6, 0, a["message"])]
    lines += [f"    run(v, {1.0 / OFFBOARD_HZ:g})"]
    return lines


def _sticks(a):
    n_sp = max(2, round(a["duration"] * STICKS_HZ))
    main = a["main"]
    lines = [f"for k in range({n_sp}):  # sticks x, y, z, r in {'POSCTL' if main == 3 else 'ALTCTL'}, "
             f"{STICKS_HZ:g} Hz for {n_sp / STICKS_HZ:g} s",
             f"    g.mav.manual_control_send(1, {a['x']}, {a['y']}, {a['z']}, {a['r']}, 0)",
             "    settle()", "    if k == 0:  # a stick input first, as PX4 wants"]
    lines += ["        " + ln for ln in _set_mode(main, 0, a["message"])]
    lines += [f"    run(v, {1.0 / STICKS_HZ:g})"]
    return lines


_RENDER = {
    "arm": _arm, "disarm": _disarm, "takeoff": _takeoff, "land": _land, "set_mode": _set_mode_step,
    "pause": _pause, "goto": _goto, "change_alt": _change_alt, "orbit": _orbit, "rtl": _rtl, "upload": _upload,
    "mission_start": _mission_start, "set_current": _set_current, "param": _param, "offboard": _offboard,
    "sticks": _sticks,
}
KINDS = tuple(_RENDER)


def code(step: Step) -> list[str]:
    """The Python lines that send ``step`` (without its wait)."""
    return _RENDER[step.kind](step.a)
