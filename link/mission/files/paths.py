"""Mission files by path: read either format (told apart by content), write the one a suffix names."""

from __future__ import annotations

import json
import os
from pathlib import Path

from link.mission.files.model import Mission, MissionFileError
from link.mission.files.qgc_plan import parse_plan, plan_text
from link.mission.files.wpl import parse_waypoints, waypoints_text

__all__ = ['FORMATS', 'read_mission', 'write_mission']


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
