"""The accepted mission, and the file that keeps it across adapter restarts (``--mission-store``).

A :class:`StoredMission` is what the vehicle holds: the MAVLink items as
uploaded (downloads serve them), the controller's items they became, and
the mission id (a hash of the content, which the controller's status
reports). The file is small JSON, written atomically (temp file + rename);
a file that cannot be read, or one of another format, is no mission.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path

from controller.model.enums import ItemKind
from controller.transport import wire
from link.mission.item import Item

__all__ = ["StoredMission", "save_mission", "load_mission"]

log = logging.getLogger("link.mission")


@dataclass(frozen=True)
class StoredMission:
    """The mission the vehicle holds (empty: none)."""

    items: tuple[Item, ...] = ()  # as uploaded: sequence number = index
    wire_items: tuple[wire.MissionItem, ...] = ()  # as given to the controller
    mission_id: int = 0


def save_mission(path: Path, mission: StoredMission) -> None:
    """Write ``mission`` to ``path`` atomically (temp file + rename)."""
    data = {
        "mission_id": mission.mission_id,
        "items": [dataclasses.asdict(i) for i in mission.items],
        "wire_items": [{**dataclasses.asdict(w), "kind": int(w.kind)} for w in mission.wire_items],
    }
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data))
    os.replace(tmp, path)


def load_mission(path: Path) -> StoredMission | None:
    """The mission in ``path``, or None (no file, unreadable, another format)."""
    try:
        data = json.loads(path.read_text())
        items = tuple(Item(**{**d, "params": tuple(float(v) for v in d["params"])}) for d in data["items"])
        wire_items = tuple(
            wire.MissionItem(ItemKind(d["kind"]), int(d["seq"]), tuple(d["pos_ned"]), float(d["param"]),
                             float(d["yaw"]), bool(d["has_yaw"]))
            for d in data["wire_items"]
        )
        return StoredMission(items, wire_items, int(data["mission_id"]))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        log.debug("no stored mission in %s: %s", path, exc)
        return None
