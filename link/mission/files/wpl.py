"""QGC WPL 110 (``.waypoints``: what MAVProxy and Mission Planner load).

The header line ``QGC WPL 110``, then one tab-separated line per item with
the columns INDEX CURRENT_WP COORD_FRAME COMMAND P1 P2 P3 P4 LAT LON ALT
AUTOCONTINUE. Line 0 is the home (frame ``MAV_FRAME_GLOBAL``, altitude above
mean sea level); mission items follow from index 1. No fence, no rally points.
"""

from __future__ import annotations

from link.mission.files.model import Home, Mission, MissionFileError, check_file_item
from link.mission.files.numbers import wpl_number
from link.mission.item import GLOBAL_FRAMES, Item

__all__ = ['WPL_HEADER', 'waypoints_text', 'parse_waypoints']


WPL_HEADER = "QGC WPL 110"


def waypoints_text(mission: Mission) -> str:
    """The mission as QGC WPL 110 text: home on line 0, items from index 1."""
    lines = [WPL_HEADER]
    for index, item in enumerate((mission.home_item(), *mission.items)):
        cols = [
            str(index),
            "1" if index == 0 else "0",
            str(item.frame),
            str(item.command),
            *(wpl_number(p) for p in item.params7()),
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
            check_file_item(item, f"{source}:{lineno}")
        rows.append((index, item))
    if not rows:
        raise MissionFileError(f"{source}: no home line (line 0)")
    home_item = rows[0][1]
    if home_item.frame not in GLOBAL_FRAMES:
        raise MissionFileError(f"{source}: line 0 (home) is in {home_item.frame_name}, not a global frame")
    home = Home(home_item.lat, home_item.lon, home_item.alt)
    return Mission(home, tuple(item for _, item in rows[1:]))
