"""TAKEOFF: a vertical climb from where the vehicle rests to the commanded altitude, then HOLD."""

from __future__ import annotations

import math

from controller.autopilot.flightplan import plan_takeoff
from controller.autopilot.modes.base import ModeError, PlannedMode, Transition
from controller.model.enums import Mode, Result, Severity
from controller.model.state import REF_POS, REF_YAW

__all__ = ["Takeoff"]


class Takeoff(PlannedMode):
    """Climb vertically (peak ``MPC_TKO_SPEED``, ``MPC_ACC_HOR``) to ``params`` m above home, then hold there.

    ``params``: the altitude above home, m; NaN or <= 0 means ``MIS_TAKEOFF_ALT``.
    """

    mode = Mode.TAKEOFF
    from_ground = True

    def altitude(self, params) -> float:
        alt = params if isinstance(params, (int, float)) else math.nan
        return alt if (math.isfinite(alt) and alt > 0) else self.ctx.settings.takeoff_alt

    def check_altitude(self, params) -> float:
        alt = self.altitude(params)
        ceiling = self.ctx.capability.limits.max_altitude_m
        if alt > ceiling:
            raise ModeError(Result.INVALID, f"takeoff altitude {alt:g} m above {ceiling:g} m")
        return alt

    def activate(self, t, ref, params=None) -> None:
        alt = self.altitude(params)
        self.fly(plan_takeoff(t, ref[REF_POS], float(ref[REF_YAW]), alt, self.ctx.settings))
        self.target_alt = alt

    def plan_ended(self, t: float) -> Transition:
        self.ctx.event(Severity.INFO, "takeoff complete")
        return Transition(Mode.HOLD)
