"""What the vehicle holds of each mission type, and the file that keeps it across adapter restarts (``--mission-store``).

A :class:`StoredPlan` is one mission type's content (mission, fence or rally
points): the MAVLink items as uploaded (downloads serve them), the request
the controller accepted for them (a
:class:`~controller.transport.wire.MissionRequest`,
:class:`~controller.transport.wire.FenceRequest` or
:class:`~controller.transport.wire.RallyRequest`) and its id (a hash of the
content; the mission's is the one the controller's status reports).

The file is small JSON holding the three plans by MAV_MISSION_TYPE (0
mission, 1 fence, 2 rally), written atomically (temp file + rename); each
request is kept as its wire encoding (hex), so reading it back goes through
the wire schema's own checks. A file that cannot be read, or one of another
format, holds nothing.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path

from controller.transport import wire
from link.mission.item import Item

__all__ = ["StoredPlan", "save_plans", "load_plans", "STORE_FORMAT"]

log = logging.getLogger("link.mission")

STORE_FORMAT = 2  # 1: the mission alone


@dataclass(frozen=True)
class StoredPlan:
    """One mission type as the vehicle holds it (empty: none)."""

    items: tuple[Item, ...] = ()  # as uploaded: sequence number = index
    request: object | None = None  # the wire request the controller accepted (None: nothing held)
    plan_id: int = 0

    @property
    def wire_items(self) -> tuple[wire.MissionItem, ...]:
        """The controller's mission items (a mission's request; nothing for the other types)."""
        return tuple(self.request.items) if isinstance(self.request, wire.MissionRequest) else ()


def save_plans(path: Path, plans: dict[int, StoredPlan]) -> None:
    """Write ``plans`` (MAV_MISSION_TYPE -> plan) to ``path`` atomically (temp file + rename)."""
    data = {
        "format": STORE_FORMAT,
        "plans": {
            str(mission_type): {
                "id": p.plan_id,
                "items": [dataclasses.asdict(i) for i in p.items],
                "request": p.request.encode().hex() if p.request is not None else None,
            }
            for mission_type, p in plans.items()
        },
    }
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data))
    os.replace(tmp, path)


def load_plans(path: Path) -> dict[int, StoredPlan] | None:
    """The plans in ``path`` by MAV_MISSION_TYPE, or None (no file, unreadable, another format)."""
    try:
        data = json.loads(path.read_text())
        if data["format"] != STORE_FORMAT:
            raise ValueError(f"format {data['format']!r}")
        out = {}
        for key, d in data["plans"].items():
            items = tuple(Item(**{**i, "params": tuple(float(v) for v in i["params"])}) for i in d["items"])
            request = wire.decode(bytes.fromhex(d["request"])) if d["request"] is not None else None
            out[int(key)] = StoredPlan(items, request, int(d["id"]))
        return out
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        log.debug("nothing stored in %s: %s", path, exc)
        return None
