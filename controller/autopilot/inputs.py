"""What the flight modes read: a frozen snapshot of the step, and the ground's streams, each with its arrival time.

The manager makes one :class:`Snapshot` per control period and keeps the
latest sample of each stream from the ground as a :class:`Stamped` (the
sample and the simulated time it came): the sticks (MANUAL_CONTROL), the
offboard setpoint (a position/velocity/acceleration setpoint or an attitude
setpoint, told apart by their types) with the one before it, the target to
follow (FOLLOW_TARGET), and the battery.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

from controller.transport.wire import (AttitudeSetpointMsg, BatteryMsg, FollowTargetMsg, ManualControlMsg,
                                       OffboardSetpointMsg)

__all__ = ["Snapshot", "Stamped", "Sticks", "Setpoint", "Battery", "OffboardSample", "Target"]

T = TypeVar("T")


@dataclass(frozen=True)
class Snapshot:
    """The step the modes see: simulated time, the state (16,; None before the first), ground contact."""

    t: float = 0.0  # s, simulated
    x: np.ndarray | None = None
    on_ground: bool = True


@dataclass(frozen=True)
class Stamped(Generic[T]):
    """A stream sample and the simulated time it arrived."""

    value: T
    t: float  # s, simulated

    def fresh(self, now: float, within: float) -> bool:
        """Came no more than ``within`` s before ``now``."""
        return now - self.t <= within


OffboardSample = OffboardSetpointMsg | AttitudeSetpointMsg
Sticks = Stamped[ManualControlMsg]
Setpoint = Stamped[OffboardSample]
Battery = Stamped[BatteryMsg]
Target = Stamped[FollowTargetMsg]
