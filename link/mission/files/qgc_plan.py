"""QGroundControl ``.plan`` JSON: the mission, with the plan's fence and rally points (:mod:`~link.mission.files.plan_fence`).

``fileType "Plan"``, ``version 1``, a ``mission`` of version 2 with
``plannedHomePosition [lat, lon, alt]`` and its ``items``: ``SimpleItem``
entries whose ``params`` are the seven MAVLink parameters (NaN written as
``null``, as QGroundControl does), and ``ComplexItem`` entries of the
transect styles (``complexItemType`` ``"survey"`` and ``"CorridorScan"``):
QGroundControl stores the simple items it generated for one inside it
(``TransectStyleComplexItem.Items``, ``TransectStyleComplexItem::_save``), and
uploads those; they are read as the items in its place (flattened: a plan
written back holds them as SimpleItems). Other complex items (structure
scan, landing patterns) are refused.
"""

from __future__ import annotations

import json

from pymavlink.dialects.v20 import all as mavlink

from link.mission.files.model import Home, Mission, MissionFileError, check_file_item
from link.mission.files.numbers import json_number, plan_number
from link.mission.files.plan_fence import RALLY_VERSION, fence_dict, fence_items, plan_point, rally_items
from link.mission.item import GLOBAL_FRAMES, RELATIVE_ALT_FRAMES, Item
from link.mission.mapping import NAV_COMMANDS

__all__ = ['PLAN_FILE_VERSION', 'PLAN_MISSION_VERSION', 'plan_dict', 'plan_text', 'parse_plan']


PLAN_FILE_VERSION = 1  # top-level "version" of a QGroundControl plan
PLAN_MISSION_VERSION = 2  # "mission.version"
GROUND_STATION = "vtol-sitl"
ALTITUDE_MODE_RELATIVE = 1  # QGroundControl AltMode: altitude relative to home
ALTITUDE_MODE_ABSOLUTE = 2  # QGroundControl AltMode: altitude above mean sea level
TRANSECT_COMPLEX_ITEMS = ("survey", "CorridorScan")  # complexItemType of TransectStyleComplexItem subclasses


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
            "params": [json_number(p) for p in item.params7()],
            "type": "SimpleItem",
        }
        if _specifies_altitude(item):
            relative = item.frame in RELATIVE_ALT_FRAMES
            entry["AMSLAltAboveTerrain"] = None
            entry["Altitude"] = json_number(item.alt)
            entry["AltitudeMode"] = ALTITUDE_MODE_RELATIVE if relative else ALTITUDE_MODE_ABSOLUTE
        items.append(dict(sorted(entry.items())))
    speed = mission.hover_speed if mission.hover_speed is not None else _mission_speed(mission)
    cruise = mission.cruise_speed if mission.cruise_speed is not None else speed
    return {
        "fileType": "Plan",
        "geoFence": fence_dict(mission),
        "groundStation": GROUND_STATION,
        "mission": {
            "cruiseSpeed": json_number(cruise),
            "firmwareType": int(mission.firmware_type),
            "globalPlanAltitudeMode": ALTITUDE_MODE_RELATIVE,
            "hoverSpeed": json_number(speed),
            "items": items,
            "plannedHomePosition": [json_number(mission.home.lat), json_number(mission.home.lon),
                                    json_number(mission.home.alt)],
            "vehicleType": mavlink.MAV_TYPE_QUADROTOR,
            "version": PLAN_MISSION_VERSION,
        },
        "rallyPoints": {"points": [plan_point(mission, it) for it in mission.rally], "version": RALLY_VERSION},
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
    home = Home(*(plan_number(v, f"{source}: plannedHomePosition") for v in home))
    raw_items = mission.get("items")
    if not isinstance(raw_items, list):
        raise MissionFileError(f"{source}: mission.items must be a list")
    items = []
    for n, raw in enumerate(raw_items):
        where = f"{source}: mission item {n}"
        if isinstance(raw, dict) and raw.get("type") == "ComplexItem":
            items.extend(_complex_items(raw, where))
        else:
            items.append(_simple_item(raw, where))

    def speed(key):
        v = mission.get(key)
        return None if v is None else plan_number(v, f"{source}: {key}")

    fw = mission.get("firmwareType", mavlink.MAV_AUTOPILOT_PX4)
    if isinstance(fw, bool) or not isinstance(fw, int):
        raise MissionFileError(f"{source}: firmwareType must be an integer")
    fence = fence_items(obj.get("geoFence"), source)
    rally = rally_items(obj.get("rallyPoints"), source)
    return Mission(home, tuple(items), speed("cruiseSpeed"), speed("hoverSpeed"), fw, fence, rally)


def _simple_item(raw, where: str) -> Item:
    """A ``SimpleItem`` entry (QGroundControl's ``MissionItem::save``)."""
    if not isinstance(raw, dict):
        raise MissionFileError(f"{where}: not an object")
    if raw.get("type") != "SimpleItem":
        raise MissionFileError(f"{where}: type {raw.get('type')!r}; only SimpleItem and the "
                               f"{' and '.join(TRANSECT_COMPLEX_ITEMS)} ComplexItems are supported")
    params = raw.get("params")
    if not isinstance(params, list) or len(params) != 7:
        raise MissionFileError(f"{where}: params must be a list of 7")
    p = [plan_number(v, where, nullable=True) for v in params]
    for key in ("command", "frame"):
        if isinstance(raw.get(key), bool) or not isinstance(raw.get(key), int):
            raise MissionFileError(f"{where}: {key} must be an integer")
    auto = raw.get("autoContinue", True)
    if not isinstance(auto, bool):
        raise MissionFileError(f"{where}: autoContinue must be true or false")
    item = Item(raw["command"], raw["frame"], tuple(p[:4]), p[4], p[5], p[6], auto)
    check_file_item(item, where)
    return item


def _complex_items(raw: dict, where: str) -> list[Item]:
    """The simple items a survey or corridor scan generated, as QGroundControl stores them inside it."""
    kind = raw.get("complexItemType")
    if kind not in TRANSECT_COMPLEX_ITEMS:
        raise MissionFileError(f"{where}: ComplexItem {kind!r}; only {' and '.join(TRANSECT_COMPLEX_ITEMS)} "
                               "(their generated items) are supported")
    inner = raw.get("TransectStyleComplexItem")
    generated = inner.get("Items") if isinstance(inner, dict) else None
    if not isinstance(generated, list) or not generated:
        raise MissionFileError(f"{where}: {kind} without its generated items (TransectStyleComplexItem.Items)")
    return [_simple_item(sub, f"{where} ({kind} item {k})") for k, sub in enumerate(generated)]
