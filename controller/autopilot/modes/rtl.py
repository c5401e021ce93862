"""RTL (PX4's AUTO.RTL): return to home or the closest rally point, descend, land, disarm."""

from __future__ import annotations

import math

from controller.autopilot.flightplan import plan_return
from controller.autopilot.modes.base import PlannedMode
from controller.model.enums import Mode, Severity

__all__ = ["Return", "return_target"]


def return_target(pos_ned, home_ned, rally) -> tuple[tuple[float, float, float], str]:
    """The closest (horizontally) of home and the rally points, and what it is, as PX4's ``RTL_TYPE`` 0 picks."""
    best, what = tuple(home_ned), "home"
    dist = math.hypot(pos_ned[0] - home_ned[0], pos_ned[1] - home_ned[1])
    for i, p in enumerate(rally):
        d = math.hypot(pos_ned[0] - p[0], pos_ned[1] - p[1])
        if d < dist:
            best, what, dist = tuple(p), f"rally point {i + 1}", d
    return best, what


class Return(PlannedMode):
    """:func:`controller.autopilot.flightplan.plan_return` to :func:`return_target`; touchdown ends it ARMED.

    The rally point's own altitude is not flown: the descent is to
    ``RTL_DESCEND_ALT`` above it and then to the ground (the ground here is
    flat at home's altitude, where a rally point's ground is too).
    """

    mode = Mode.RTL

    def activate(self, t, ref, params=None) -> None:
        ctx = self.ctx
        target, what = return_target(ref[0:3], ctx.home_ned, ctx.rally)
        ground = (target[0], target[1], ctx.home_ned[2])
        self.fly(plan_return(t, ref, ground, ctx.settings))
        self.target_ned = ground
        ctx.event(Severity.INFO, f"returning to {what}")
