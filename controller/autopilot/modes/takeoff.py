"""TAKEOFF: a vertical climb from where the vehicle rests to the commanded altitude, then HOLD."""

from __future__ import annotations

import math

from controller.autopilot.flightplan import SAME_POINT_M, finish, is_moving, plan_takeoff, start_from
from controller.autopilot.modes.base import ModeError, PlannedMode, Transition
from controller.model.enums import Mode, Result, Severity
from controller.model.state import REF_POS, REF_YAW
from controller.trajectory.min_snap import PiecewisePolynomial, climb

__all__ = ["Takeoff"]


class Takeoff(PlannedMode):
    """Climb vertically (peak ``MPC_TKO_SPEED``, ``MPC_ACC_HOR``) to ``params`` m above home, then hold there.

    ``params``: the altitude above home, m; NaN or <= 0 means ``MIS_TAKEOFF_ALT``.
    """

    mode = Mode.TAKEOFF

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
        """From rest on the ground: the climb. In the air (PX4's takeoff taken in flight): brake, then climb to
        the altitude from where the vehicle stopped, or, already higher, hold there."""
        alt = self.altitude(params)
        s = self.ctx.settings
        self.target_alt = alt
        if not is_moving(ref) and self.ctx.on_ground:
            self.fly(plan_takeoff(t, ref[REF_POS], float(ref[REF_YAW]), alt, s))
            return
        legs, t1, pos, yaw = start_from(t, ref, s)
        if -pos[2] >= alt - SAME_POINT_M:
            self.ctx.event(Severity.INFO, "already higher than takeoff altitude")
            legs.append(PiecewisePolynomial.constant(t1, pos, yaw))
            self.fly(finish(legs, (), t, t1, False))
            return
        c = climb(t1, pos, -alt, s.climb_speed, s.acc_max, yaw)
        self.fly(finish([*legs, c], (), t, c.duration, False))

    def apply(self, t, ref, params) -> None:
        """A new takeoff altitude while climbing: from the reference in force."""
        self.activate(t, ref, params)

    def plan_ended(self, t: float) -> Transition:
        self.ctx.event(Severity.INFO, "takeoff complete")
        return Transition(Mode.HOLD)
