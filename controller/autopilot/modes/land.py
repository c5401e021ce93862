"""LAND: stop smoothly, descend at the land speed, touchdown, ARMED on the ground."""

from __future__ import annotations

from controller.autopilot.flightplan import plan_land
from controller.autopilot.modes.base import PlannedMode
from controller.model.enums import Mode

__all__ = ["Land"]


class Land(PlannedMode):
    """Brake from the reference in force, then descend at ``MPC_LAND_SPEED`` until the touchdown is confirmed."""

    mode = Mode.LAND

    def activate(self, t, ref, params=None) -> None:
        self.fly(plan_land(t, ref, self.ctx.settings))
