"""The three mission types as one interface: what each accepts item by item, and what the whole becomes.

The MAVLink mission protocol moves three kinds of content with the same
messages, told apart by ``mission_type`` (MAV_MISSION_TYPE): the mission
(MISSION), the geofence (FENCE) and the rally points (RALLY). The protocol
(:mod:`link.handlers.missions`) has one code path for all three; what
differs is a :class:`PlanType`:

- ``check(item, before)``: one item as it arrives, after ``before``
  (:mod:`link.mission.checks`), its MAV_MISSION_RESULT;
- ``convert(items, home, cruise, start_ne)``: the whole upload -> the
  controller's request (:mod:`link.mission.convert`), or the result that
  refuses it;
- ``cleared()``: the request that empties it on the controller;
- ``max_count``: the most items an upload may hold (more: NO_SPACE, on the
  count alone): the mission's capability limit, the wire schema's vertex
  limit for a fence and its point limit for rally points;
- ``announce(items)``: what to say once an upload is accepted (the mission:
  its ignored payload items, once per upload, as ``"N payload items ignored:
  ..."``).
"""

from __future__ import annotations

import collections
from dataclasses import dataclass
from types import MappingProxyType
from typing import Callable, Sequence

from pymavlink.dialects.v20 import all as mavlink

from controller.autopilot.mission.capability import CAPABILITY
from controller.model.enums import ItemKind
from controller.transport import wire
from link.geodesy import Home
from link.mission.checks import Verdict, check_fence_item, check_item, check_rally_item
from link.mission.convert import Conversion, fence_to_wire, rally_to_wire, to_wire
from link.mission.item import Item
from link.mission.mapping import KIND_OF_COMMAND, command_name

__all__ = ["PlanType", "PLAN_TYPES", "MISSION", "FENCE", "RALLY", "ignored_summary"]

M = mavlink
MISSION = M.MAV_MISSION_TYPE_MISSION
FENCE = M.MAV_MISSION_TYPE_FENCE
RALLY = M.MAV_MISSION_TYPE_RALLY


@dataclass(frozen=True)
class PlanType:
    """One mission type: its number, its name in texts, and its rules (module docstring)."""

    mission_type: int
    name: str
    max_count: int
    check: Callable[[Item, Sequence[Item]], Verdict]
    convert: Callable[[list[Item], Home, float, tuple[float, float]], Conversion]
    cleared: Callable[[], object]
    announce: Callable[[Sequence[Item]], str | None] = lambda items: None


def ignored_summary(items: Sequence[Item]) -> str | None:
    """``"N payload items ignored: NAME xK, ..."`` for the items flown past, or None when there are none."""
    names = collections.Counter(command_name(i.command) for i in items
                                if KIND_OF_COMMAND.get(i.command) == ItemKind.IGNORED)
    if not names:
        return None
    listed = ", ".join(name if n == 1 else f"{name} x{n}" for name, n in names.items())
    return f"{sum(names.values())} payload items ignored: {listed}"


#: MAV_MISSION_TYPE -> its rules.
PLAN_TYPES = MappingProxyType({
    MISSION: PlanType(MISSION, "mission", CAPABILITY.limits.max_items,
                      lambda item, before: check_item(item),
                      lambda items, home, cruise, start: to_wire(items, home, cruise, start),
                      lambda: wire.MissionRequest(0, (), cruise_speed=0.0), ignored_summary),
    FENCE: PlanType(FENCE, "fence", wire.MAX_FENCE_VERTICES, check_fence_item,
                    lambda items, home, cruise, start: fence_to_wire(items, home),
                    wire.FenceRequest),
    RALLY: PlanType(RALLY, "rally points", wire.MAX_RALLY_POINTS, check_rally_item,
                    lambda items, home, cruise, start: rally_to_wire(items, home),
                    wire.RallyRequest),
})
