"""Mission files: QGC WPL 110 (``.waypoints``) and QGroundControl ``.plan`` JSON.

Both formats are read to, and written from, one model: a :class:`Mission` is a
:class:`Home` (the position the file states the mission is planned about) and
a tuple of :class:`link.mission.item.Item` (command, frame, param1..4,
latitude/x, longitude/y, altitude/z: the link's one mission item type). The home is *not* among the items: a
ground station uploading to this vehicle sends ``items`` as sequence 0..N-1,
as QGroundControl does for a non-ArduPilot autopilot.

- ``.waypoints`` (QGC WPL 110, what MAVProxy and Mission Planner load): the
  header line ``QGC WPL 110``, then one tab-separated line per item with the
  columns INDEX CURRENT_WP COORD_FRAME COMMAND P1 P2 P3 P4 LAT LON ALT
  AUTOCONTINUE. Line 0 is the home (frame ``MAV_FRAME_GLOBAL``, altitude above
  mean sea level); mission items follow from index 1.
- ``.plan`` (QGroundControl): ``fileType "Plan"``, ``version 1``, a
  ``mission`` of version 2 with ``plannedHomePosition [lat, lon, alt]`` and
  ``SimpleItem`` entries whose ``params`` are the seven MAVLink parameters
  (NaN written as ``null``, as QGroundControl does), plus empty ``geoFence``
  and ``rallyPoints``.

Command and frame numbers are pymavlink's (``MAV_CMD_*``, ``MAV_FRAME_*``: the
same numbers as ``mavutil.mavlink``). Whether the vehicle flies a mission
(:func:`check_flyable`) is the capability table's answer, item by item
(:func:`link.mission.checks.check_item`). Nothing here depends on the wire
schema or the simulator.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import all as mavlink

from link import geodesy
from link.mission.checks import check_item
from link.mission.item import GLOBAL_FRAMES, LOCAL_FRAMES, RELATIVE_ALT_FRAMES, Item
from link.mission.mapping import NAV_COMMANDS

__all__ = [
    "MissionFileError", "Home", "DEFAULT_HOME", "Mission", "FORMATS",
    "read_mission", "write_mission", "parse_waypoints", "waypoints_text", "parse_plan", "plan_dict", "plan_text",
    "check_flyable",
]

WPL_HEADER = "QGC WPL 110"
PLAN_FILE_VERSION = 1  # top-level "version" of a QGroundControl plan
PLAN_MISSION_VERSION = 2  # "mission.version"
GROUND_STATION = "vtol-sitl"
ALTITUDE_MODE_RELATIVE = 1  # QGroundControl AltMode: altitude relative to home
ALTITUDE_MODE_ABSOLUTE = 2  # QGroundControl AltMode: altitude above mean sea level

class MissionFileError(ValueError):
    """A mission file that cannot be read, or a mission the vehicle cannot fly."""


@dataclass(frozen=True)
class Home(geodesy.Home):
    """The position a mission is planned about: the adapter's NED origin, with file errors."""

    def __post_init__(self) -> None:
        try:
            super().__post_init__()
        except ValueError as exc:
            raise MissionFileError(str(exc)) from exc

    @classmethod
    def parse(cls, text: str) -> "Home":
        """``"LAT,LON,ALT"`` (deg, deg, m AMSL), as given to ``--home``."""
        try:
            return super().parse(text)
        except MissionFileError:
            raise
        except ValueError as exc:
            raise MissionFileError(str(exc)) from exc


#: Where missions are planned unless told otherwise: the adapter's default home.
DEFAULT_HOME = Home(*geodesy.DEFAULT_HOME)


@dataclass(frozen=True)
class Mission:
    """A home and the items to upload (sequence 0..N-1); speeds as a ``.plan`` states them."""

    home: Home
    items: tuple[Item, ...]
    cruise_speed: float | None = None  # m/s, QGroundControl "cruiseSpeed" (None: not stated)
    hover_speed: float | None = None  # m/s, QGroundControl "hoverSpeed" (None: not stated)
    firmware_type: int = mavlink.MAV_AUTOPILOT_PX4  # MAV_AUTOPILOT of .plan: the adapter presents itself as PX4

    def home_item(self) -> Item:
        """The home as WPL line 0 carries it (NAV_WAYPOINT, MAV_FRAME_GLOBAL, altitude AMSL)."""
        return Item(
            mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL, (0.0, 0.0, 0.0, 0.0),
            self.home.lat, self.home.lon, self.home.alt,
        )


# --------------------------------------------------------------------------
# Number formatting: shortest text that reads back to the same float
# --------------------------------------------------------------------------
def _num(v: float) -> str:
    v = float(v)
    if v == 0.0:
        return "0"  # also folds -0.0
    if math.isfinite(v) and v == int(v) and abs(v) < 1e15:
        return str(int(v))
    return repr(v)


def _json_num(v: float):
    v = float(v)
    if math.isnan(v):
        return None  # QGroundControl writes NaN as null
    if not math.isfinite(v):
        raise MissionFileError(f"{v}: not a number a .plan can hold")
    if v == int(v) and abs(v) < 1e15:
        return int(v)
    return v


# --------------------------------------------------------------------------
# QGC WPL 110
# --------------------------------------------------------------------------
def waypoints_text(mission: Mission) -> str:
    """The mission as QGC WPL 110 text: home on line 0, items from index 1."""
    lines = [WPL_HEADER]
    for index, item in enumerate((mission.home_item(), *mission.items)):
        cols = [
            str(index),
            "1" if index == 0 else "0",
            str(item.frame),
            str(item.command),
            *(_num(p) for p in item.params7()),
            "1" if item.autocontinue else "0",
        ]
        lines.append("\t".join(cols))
    return "\n".join(lines) + "\n"


def parse_waypoints(text: str, source: str = "<text>") -> Mission:
    """Read QGC WPL 110 text; line 0 is the home, the rest are the items."""
    lines = text.splitlines()
    if not lines or lines[0].strip() != WPL_HEADER:
        first = lines[0].strip() if lines else ""
        raise MissionFileError(f"{source}: not a QGC WPL 110 file (first line {first[:40]!r})")
    rows: list[tuple[int, Item]] = []
    for lineno, raw in enumerate(lines[1:], start=2):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        cols = line.split()
        if len(cols) != 12:
            raise MissionFileError(f"{source}:{lineno}: {len(cols)} columns, expected 12")
        try:
            index, current, frame, command = (int(c) for c in cols[:4])
            nums = [float(c) for c in cols[4:11]]
            autocontinue = int(cols[11])
        except ValueError as exc:
            raise MissionFileError(f"{source}:{lineno}: {exc}") from exc
        del current
        if index != len(rows):
            raise MissionFileError(f"{source}:{lineno}: index {index}, expected {len(rows)}")
        item = Item(command, frame, tuple(nums[:4]), nums[4], nums[5], nums[6], bool(autocontinue))
        if rows:  # line 0 is the home: Mission Planner writes it with command 0
            _check_item(item, f"{source}:{lineno}")
        rows.append((index, item))
    if not rows:
        raise MissionFileError(f"{source}: no home line (line 0)")
    home_item = rows[0][1]
    if home_item.frame not in GLOBAL_FRAMES:
        raise MissionFileError(f"{source}: line 0 (home) is in {home_item.frame_name}, not a global frame")
    home = Home(home_item.lat, home_item.lon, home_item.alt)
    return Mission(home, tuple(item for _, item in rows[1:]))


# --------------------------------------------------------------------------
# QGroundControl .plan
# --------------------------------------------------------------------------
def _specifies_altitude(item: Item) -> bool:
    return item.frame in GLOBAL_FRAMES and item.command in NAV_COMMANDS | {
        mavlink.MAV_CMD_NAV_LOITER_UNLIM,
        mavlink.MAV_CMD_NAV_LOITER_TURNS,
        mavlink.MAV_CMD_NAV_LOITER_TO_ALT,
    }


def plan_dict(mission: Mission) -> dict:
    """The mission as a QGroundControl plan (a JSON-ready dict)."""
    items = []
    for n, item in enumerate(mission.items, start=1):
        entry = {
            "autoContinue": bool(item.autocontinue),
            "command": int(item.command),
            "doJumpId": n,
            "frame": int(item.frame),
            "params": [_json_num(p) for p in item.params7()],
            "type": "SimpleItem",
        }
        if _specifies_altitude(item):
            relative = item.frame in RELATIVE_ALT_FRAMES
            entry["AMSLAltAboveTerrain"] = None
            entry["Altitude"] = _json_num(item.alt)
            entry["AltitudeMode"] = ALTITUDE_MODE_RELATIVE if relative else ALTITUDE_MODE_ABSOLUTE
        items.append(dict(sorted(entry.items())))
    speed = mission.hover_speed if mission.hover_speed is not None else _mission_speed(mission)
    cruise = mission.cruise_speed if mission.cruise_speed is not None else speed
    return {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": GROUND_STATION,
        "mission": {
            "cruiseSpeed": _json_num(cruise),
            "firmwareType": int(mission.firmware_type),
            "globalPlanAltitudeMode": ALTITUDE_MODE_RELATIVE,
            "hoverSpeed": _json_num(speed),
            "items": items,
            "plannedHomePosition": [_json_num(mission.home.lat), _json_num(mission.home.lon),
                                    _json_num(mission.home.alt)],
            "vehicleType": mavlink.MAV_TYPE_QUADROTOR,
            "version": PLAN_MISSION_VERSION,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": PLAN_FILE_VERSION,
    }


def _mission_speed(mission: Mission) -> float:
    for item in mission.items:
        if item.command == mavlink.MAV_CMD_DO_CHANGE_SPEED and item.params[1] > 0:
            return float(item.params[1])
    return 5.0  # m/s, QGroundControl's default hover speed


def plan_text(mission: Mission) -> str:
    """The plan as JSON text (indent 4, keys sorted, as QGroundControl writes it)."""
    return json.dumps(plan_dict(mission), indent=4, sort_keys=True, allow_nan=False) + "\n"


def _plan_number(value, where: str, *, nullable: bool = False) -> float:
    if value is None and nullable:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MissionFileError(f"{where}: {value!r} is not a number")
    return float(value)


def parse_plan(obj, source: str = "<plan>") -> Mission:
    """Read a QGroundControl plan (the decoded JSON)."""
    if not isinstance(obj, dict) or obj.get("fileType") != "Plan":
        raise MissionFileError(f"{source}: not a QGroundControl plan (fileType is not \"Plan\")")
    mission = obj.get("mission")
    if not isinstance(mission, dict):
        raise MissionFileError(f"{source}: no \"mission\" object")
    if mission.get("version") != PLAN_MISSION_VERSION:
        raise MissionFileError(f"{source}: mission version {mission.get('version')!r}, expected 2")
    home = mission.get("plannedHomePosition")
    if not isinstance(home, list) or len(home) != 3:
        raise MissionFileError(f"{source}: plannedHomePosition must be [lat, lon, alt]")
    home = Home(*(_plan_number(v, f"{source}: plannedHomePosition") for v in home))
    raw_items = mission.get("items")
    if not isinstance(raw_items, list):
        raise MissionFileError(f"{source}: mission.items must be a list")
    items = []
    for n, raw in enumerate(raw_items):
        where = f"{source}: mission item {n}"
        if not isinstance(raw, dict):
            raise MissionFileError(f"{where}: not an object")
        if raw.get("type") != "SimpleItem":
            raise MissionFileError(f"{where}: type {raw.get('type')!r}; only SimpleItem is supported")
        params = raw.get("params")
        if not isinstance(params, list) or len(params) != 7:
            raise MissionFileError(f"{where}: params must be a list of 7")
        p = [_plan_number(v, where, nullable=True) for v in params]
        for key in ("command", "frame"):
            if isinstance(raw.get(key), bool) or not isinstance(raw.get(key), int):
                raise MissionFileError(f"{where}: {key} must be an integer")
        auto = raw.get("autoContinue", True)
        if not isinstance(auto, bool):
            raise MissionFileError(f"{where}: autoContinue must be true or false")
        item = Item(raw["command"], raw["frame"], tuple(p[:4]), p[4], p[5], p[6], auto)
        _check_item(item, where)
        items.append(item)

    def speed(key):
        v = mission.get(key)
        return None if v is None else _plan_number(v, f"{source}: {key}")

    fw = mission.get("firmwareType", mavlink.MAV_AUTOPILOT_PX4)
    if isinstance(fw, bool) or not isinstance(fw, int):
        raise MissionFileError(f"{source}: firmwareType must be an integer")
    return Mission(home, tuple(items), speed("cruiseSpeed"), speed("hoverSpeed"), fw)


# --------------------------------------------------------------------------
# Checks
# --------------------------------------------------------------------------
def _check_item(item: Item, where: str) -> None:
    if item.frame not in mavlink.enums["MAV_FRAME"]:
        raise MissionFileError(f"{where}: unknown frame {item.frame}")
    if item.command not in mavlink.enums["MAV_CMD"]:
        raise MissionFileError(f"{where}: unknown command {item.command}")
    if item.frame in GLOBAL_FRAMES or item.frame in LOCAL_FRAMES:
        if not all(math.isfinite(v) for v in (item.lat, item.lon, item.alt)):
            raise MissionFileError(f"{where}: position is not finite")
    if item.frame in GLOBAL_FRAMES and item.command in NAV_COMMANDS:
        if not (-90.0 <= item.lat <= 90.0 and -180.0 <= item.lon <= 180.0):
            raise MissionFileError(f"{where}: latitude {item.lat} or longitude {item.lon} out of range")


def check_flyable(mission: Mission) -> None:
    """Raise :class:`MissionFileError` naming the first item this vehicle would refuse.

    Each item is judged as the mission protocol judges it on upload
    (:func:`link.mission.checks.check_item`, from the capability table): its
    command, its frame, its parameters and its position.
    """
    if not mission.items:
        raise MissionFileError("the mission has no items")
    for seq, item in enumerate(mission.items):
        verdict = check_item(item)
        if not verdict.accepted:
            raise MissionFileError(f"item {seq}: {verdict.text}")


# --------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------
FORMATS = {".waypoints": "waypoints", ".plan": "plan"}


def read_mission(path: str | os.PathLike) -> Mission:
    """Read a ``.waypoints`` (QGC WPL 110) or ``.plan`` file, told apart by content."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise MissionFileError(f"{path}: no such mission file") from exc
    except IsADirectoryError as exc:
        raise MissionFileError(f"{path}: is a directory, not a mission file") from exc
    except UnicodeDecodeError as exc:
        raise MissionFileError(f"{path}: not a text file") from exc
    if text.lstrip().startswith("{"):
        try:
            obj = json.loads(text)
        except json.JSONDecodeError as exc:
            raise MissionFileError(f"{path}: invalid JSON ({exc})") from exc
        return parse_plan(obj, str(path))
    return parse_waypoints(text, str(path))


def write_mission(mission: Mission, path: str | os.PathLike, fmt: str | None = None) -> Path:
    """Write ``mission`` to ``path`` as ``fmt`` ("waypoints" or "plan"; default from the suffix)."""
    path = Path(path)
    fmt = fmt or FORMATS.get(path.suffix)
    if fmt == "waypoints":
        text = waypoints_text(mission)
    elif fmt == "plan":
        text = plan_text(mission)
    else:
        raise MissionFileError(f"{path}: cannot tell the format; use .waypoints or .plan")
    path.write_text(text, encoding="utf-8", newline="\n")
    return path
