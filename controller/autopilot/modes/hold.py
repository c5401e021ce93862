"""HOLD (PX4's AUTO.LOITER): stop smoothly from the reference in force and hover there."""

from __future__ import annotations

from controller.autopilot.mission.plan import plan_hold
from controller.autopilot.modes.base import PlannedMode
from controller.model.enums import Mode

__all__ = ["Hold"]


class Hold(PlannedMode):
    """A C^4 brake from the reference in force (``AP_ACC_MAX``, ``AP_YAW_RATE``), then at rest."""

    mode = Mode.HOLD
    needs_flying = True

    def activate(self, t, ref, params=None) -> None:
        self.fly(plan_hold(t, ref, self.ctx.settings))
