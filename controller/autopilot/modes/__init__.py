"""The flight modes, one module each, and the registry the autopilot chooses from.

Adding a mode: a module here with a :class:`~controller.autopilot.modes.base.FlightMode`
subclass, its :class:`~controller.model.enums.Mode` number, one line in
:data:`REGISTRY`, and its PX4 custom mode in :mod:`link.modes`.
"""

from __future__ import annotations

from controller.autopilot.modes.base import FlightMode
from controller.autopilot.modes.descend import Descend
from controller.autopilot.modes.follow import Follow
from controller.autopilot.modes.hold import Hold
from controller.autopilot.modes.idle import Armed, Disarmed
from controller.autopilot.modes.land import Land
from controller.autopilot.modes.manual import Altitude, Position
from controller.autopilot.modes.mission import MissionMode
from controller.autopilot.modes.offboard import Offboard
from controller.autopilot.modes.orbit import Orbit
from controller.autopilot.modes.rtl import Return
from controller.autopilot.modes.takeoff import Takeoff
from controller.autopilot.modes.track import Track
from controller.model.enums import Mode

__all__ = ["REGISTRY"]

#: Every flight mode by its number.
REGISTRY: dict[Mode, type[FlightMode]] = {
    Mode.DISARMED: Disarmed,
    Mode.ARMED: Armed,
    Mode.TAKEOFF: Takeoff,
    Mode.MISSION: MissionMode,
    Mode.HOLD: Hold,
    Mode.LAND: Land,
    Mode.TRACK: Track,
    Mode.RTL: Return,
    Mode.ORBIT: Orbit,
    Mode.POSITION: Position,
    Mode.ALTITUDE: Altitude,
    Mode.OFFBOARD: Offboard,
    Mode.DESCEND: Descend,
    Mode.FOLLOW: Follow,
}
