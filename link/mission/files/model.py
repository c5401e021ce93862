"""What a mission file holds: a :class:`Mission` (home, items, fence, rally points), and its errors.

Both formats (:mod:`~link.mission.files.wpl`, :mod:`~link.mission.files.qgc_plan`)
read to and write from this one model. The home is *not* among the items: a
ground station uploading to this vehicle sends ``items`` as sequence 0..N-1,
as QGroundControl does for a non-ArduPilot autopilot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import all as mavlink

from link import geodesy
from link.mission.item import GLOBAL_FRAMES, LOCAL_FRAMES, Item
from link.mission.mapping import NAV_COMMANDS

__all__ = ['MissionFileError', 'Home', 'DEFAULT_HOME', 'Mission', 'check_file_item']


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
    """A home and the items to upload (sequence 0..N-1); speeds as a ``.plan`` states them; its fence and rally points."""

    home: Home
    items: tuple[Item, ...]
    cruise_speed: float | None = None  # m/s, QGroundControl "cruiseSpeed" (None: not stated)
    hover_speed: float | None = None  # m/s, QGroundControl "hoverSpeed" (None: not stated)
    firmware_type: int = mavlink.MAV_AUTOPILOT_PX4  # MAV_AUTOPILOT of .plan: the adapter presents itself as PX4
    fence: tuple[Item, ...] = ()  # mission type FENCE: polygons' vertices, then circles, then the return point
    rally: tuple[Item, ...] = ()  # mission type RALLY: the rally points

    def home_item(self) -> Item:
        """The home as WPL line 0 carries it (NAV_WAYPOINT, MAV_FRAME_GLOBAL, altitude AMSL)."""
        return Item(
            mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL, (0.0, 0.0, 0.0, 0.0),
            self.home.lat, self.home.lon, self.home.alt,
        )


def check_file_item(item: Item, where: str) -> None:
    """A file's item that names an unknown frame or command, or a position that is not a place: refused."""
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
