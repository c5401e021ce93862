"""The idle modes: disarmed, and armed on the ground (with PX4's auto-disarm after a landing)."""

from __future__ import annotations

from controller.autopilot.modes.base import FlightMode, Transition
from controller.model.enums import Mode, Severity

__all__ = ["Disarmed", "Armed"]


class Disarmed(FlightMode):
    """Motors off: the command is 0 N, 0 N m and the control law does not run."""

    mode = Mode.DISARMED
    flying = False


class Armed(FlightMode):
    """Armed, idle on the ground (0 N). After a touchdown it disarms ``COM_DISARM_LAND`` s later (<= 0: never).

    As PX4 (2 s by default).
    ``activate``'s parameter is the simulated time of the touchdown, or None when armed by command.
    """

    mode = Mode.ARMED
    flying = False

    def activate(self, t, ref, params=None) -> None:
        self.touchdown_t = params

    def update(self, t: float, on_ground: bool) -> Transition | None:
        delay = self.ctx.settings.disarm_delay
        if self.touchdown_t is not None and delay > 0 and t - self.touchdown_t >= delay - 1e-9:
            self.touchdown_t = None
            return Transition(Mode.DISARMED, then=(Severity.INFO, "disarmed after landing"))
        return None
