"""A QGroundControl ``.plan``'s ``geoFence`` and ``rallyPoints``, to and from the items a ground station uploads.

``geoFence`` version 2: ``polygons`` (``inclusion`` and ``polygon``
``[[lat, lon], ...]``), ``circles`` (``inclusion`` and ``circle``
``{center: [lat, lon], radius}``) and an optional ``breachReturn``
``[lat, lon, alt]``, read to the items QGroundControl's
``GeoFenceManager::sendToVehicle`` uploads: every vertex a
NAV_FENCE_POLYGON_VERTEX_INCLUSION/EXCLUSION in MAV_FRAME_GLOBAL with param1
the vertex count, a circle a NAV_FENCE_CIRCLE_INCLUSION/EXCLUSION with param1
the radius, the return point a NAV_FENCE_RETURN_POINT in
MAV_FRAME_GLOBAL_RELATIVE_ALT; a geoFence of version 1 is ignored, as
QGroundControl ignores it. ``rallyPoints`` version 2: ``points``
``[[lat, lon, alt], ...]``, each a NAV_RALLY_POINT in
MAV_FRAME_GLOBAL_RELATIVE_ALT (``RallyPointManager``). Fence and rally items
go with ``autocontinue`` 0, as QGroundControl sends them.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import all as mavlink

from link.mission.checks import vertex_count
from link.mission.files.model import Mission, MissionFileError
from link.mission.files.numbers import json_number, plan_number
from link.mission.item import RELATIVE_ALT_FRAMES, Item
from link.mission.mapping import FENCE_CIRCLE_COMMANDS, FENCE_INCLUSION_COMMANDS, FENCE_POLYGON_COMMANDS, \
    RALLY_COMMAND

__all__ = ['GEOFENCE_VERSION', 'FENCE_SHAPE_VERSION', 'RALLY_VERSION', 'plan_point', 'fence_dict', 'plan_latlon', 'plan_version', 'fence_items', 'rally_items']


GEOFENCE_VERSION = 2  # "geoFence.version" (GeoFenceController::_jsonCurrentVersion)
FENCE_SHAPE_VERSION = 1  # a polygon's or circle's "version" (QGCFencePolygon, QGCFenceCircle)
RALLY_VERSION = 2  # "rallyPoints.version"


def plan_point(mission: Mission, item: Item) -> list:
    """``[lat, lon, alt above home]`` of a fence return point or rally point, as a .plan holds it."""
    alt = item.alt if item.frame in RELATIVE_ALT_FRAMES else item.alt - mission.home.alt
    return [json_number(item.lat), json_number(item.lon), json_number(alt)]


def fence_dict(mission: Mission) -> dict:
    """The fence as QGroundControl's ``geoFence`` (polygons, circles, breachReturn; version 2)."""
    polygons, circles, out = [], [], {}
    vertices: list[Item] = []
    for it in mission.fence:
        if it.command in FENCE_POLYGON_COMMANDS:
            vertices.append(it)
            if len(vertices) == vertex_count(it):
                polygons.append({"inclusion": it.command in FENCE_INCLUSION_COMMANDS,
                                 "polygon": [[json_number(v.lat), json_number(v.lon)] for v in vertices],
                                 "version": FENCE_SHAPE_VERSION})
                vertices = []
        elif it.command in FENCE_CIRCLE_COMMANDS:
            circles.append({"circle": {"center": [json_number(it.lat), json_number(it.lon)],
                                       "radius": json_number(it.params[0])},
                            "inclusion": it.command in FENCE_INCLUSION_COMMANDS, "version": FENCE_SHAPE_VERSION})
        elif it.command == mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT:
            out["breachReturn"] = plan_point(mission, it)
    if vertices:
        raise MissionFileError(f"the fence's last polygon has {len(vertices)} of its {vertex_count(vertices[0])} "
                               "vertices")
    return {**out, "circles": circles, "polygons": polygons, "version": GEOFENCE_VERSION}


def plan_latlon(value, where: str, n: int = 2) -> list[float]:
    """``[lat, lon]`` (or with ``n`` 3, ``[lat, lon, alt]``) read from a .plan, in range."""
    if not isinstance(value, list) or len(value) != n:
        raise MissionFileError(f"{where}: expected [{', '.join(('lat', 'lon', 'alt')[:n])}]")
    out = [plan_number(v, where) for v in value]
    if not (-90.0 <= out[0] <= 90.0 and -180.0 <= out[1] <= 180.0):
        raise MissionFileError(f"{where}: latitude {out[0]} or longitude {out[1]} out of range")
    return out


def plan_version(obj: dict, key: str, where: str, expected: int) -> None:
    """Refuse a section ``key`` whose version is not ``expected``."""
    if obj.get("version") != expected:
        raise MissionFileError(f"{where}: {key} version {obj.get('version')!r}, expected {expected}")


def fence_items(fence, source: str) -> tuple[Item, ...]:
    """``geoFence`` -> the fence items QGroundControl uploads (module docstring); version 1 or none: no fence."""
    if fence is None:
        return ()
    if not isinstance(fence, dict):
        raise MissionFileError(f"{source}: geoFence must be an object")
    if fence.get("version", 1) == 1:
        return ()  # QGroundControl ignores a version 1 fence
    plan_version(fence, "geoFence", source, GEOFENCE_VERSION)
    items: list[Item] = []
    for key in ("polygons", "circles"):
        if not isinstance(fence.get(key, []), list):
            raise MissionFileError(f"{source}: geoFence.{key} must be a list")
    for k, poly in enumerate(fence.get("polygons", [])):
        where = f"{source}: geoFence polygon {k}"
        if not isinstance(poly, dict) or not isinstance(poly.get("polygon"), list):
            raise MissionFileError(f"{where}: expected {{inclusion, polygon: [[lat, lon], ...]}}")
        inclusion = poly.get("inclusion", True)
        if not isinstance(inclusion, bool):
            raise MissionFileError(f"{where}: inclusion must be true or false")
        cmd = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION if inclusion else \
            mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
        vertices = [plan_latlon(v, where) for v in poly["polygon"]]
        items.extend(Item(cmd, mavlink.MAV_FRAME_GLOBAL, (float(len(vertices)), 0.0, 0.0, 0.0), lat, lon, 0.0, False)
                     for lat, lon in vertices)
    for k, circ in enumerate(fence.get("circles", [])):
        where = f"{source}: geoFence circle {k}"
        inner = circ.get("circle") if isinstance(circ, dict) else None
        if not isinstance(inner, dict):
            raise MissionFileError(f"{where}: expected {{inclusion, circle: {{center: [lat, lon], radius}}}}")
        inclusion = circ.get("inclusion", True)
        if not isinstance(inclusion, bool):
            raise MissionFileError(f"{where}: inclusion must be true or false")
        lat, lon = plan_latlon(inner.get("center"), where)
        radius = plan_number(inner.get("radius"), where)
        cmd = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION if inclusion else mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
        items.append(Item(cmd, mavlink.MAV_FRAME_GLOBAL, (radius, 0.0, 0.0, 0.0), lat, lon, 0.0, False))
    if "breachReturn" in fence:
        lat, lon, alt = plan_latlon(fence["breachReturn"], f"{source}: geoFence breachReturn", 3)
        items.append(Item(mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                          (0.0, 0.0, 0.0, 0.0), lat, lon, alt, False))
    return tuple(items)


def rally_items(rally, source: str) -> tuple[Item, ...]:
    """``rallyPoints`` -> NAV_RALLY_POINT items (altitude above home)."""
    if rally is None:
        return ()
    if not isinstance(rally, dict) or not isinstance(rally.get("points", []), list):
        raise MissionFileError(f"{source}: rallyPoints must be an object with a list of points")
    if not rally.get("points"):
        return ()
    plan_version(rally, "rallyPoints", source, RALLY_VERSION)
    return tuple(Item(RALLY_COMMAND, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, (0.0, 0.0, 0.0, 0.0), *plan_latlon(
        p, f"{source}: rally point {k}", 3), False) for k, p in enumerate(rally["points"]))
