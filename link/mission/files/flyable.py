"""Whether this vehicle flies a mission read from a file: the capability table's answer, item by item."""

from __future__ import annotations

from link.mission.checks import check_fence_item, check_item, check_rally_item, open_polygon
from link.mission.files.model import Mission, MissionFileError

__all__ = ['check_flyable']


def check_flyable(mission: Mission) -> None:
    """Raise :class:`MissionFileError` naming the first item this vehicle would refuse.

    Each item is judged as the mission protocol judges it on upload
    (:func:`link.mission.checks.check_item`, from the capability table): its
    command, its frame, its parameters and its position; the fence's items
    and rally points likewise (:func:`link.mission.checks.check_fence_item`,
    ``check_rally_item``).
    """
    if not mission.items:
        raise MissionFileError("the mission has no items")
    for seq, item in enumerate(mission.items):
        verdict = check_item(item)
        if not verdict.accepted:
            raise MissionFileError(f"item {seq}: {verdict.text}")
    for seq, item in enumerate(mission.fence):
        verdict = check_fence_item(item, mission.fence[:seq])
        if not verdict.accepted:
            raise MissionFileError(f"fence item {seq}: {verdict.text}")
    opened = open_polygon(mission.fence)
    if opened is not None:
        raise MissionFileError(f"the fence ends after {opened[2]} of the {opened[1]} vertices of its last polygon")
    for seq, item in enumerate(mission.rally):
        verdict = check_rally_item(item)
        if not verdict.accepted:
            raise MissionFileError(f"rally point {seq}: {verdict.text}")
