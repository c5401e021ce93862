"""HOLD (PX4's AUTO.LOITER): stop smoothly and hover; or, given a target, fly there and hover (go-to).

PX4 answers DO_REPOSITION in Hold: the vehicle flies to the position on a
smooth path and loiters there; a new reposition while one is under way
starts from the reference in force. So does this mode (:class:`Reposition`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller.autopilot.flightplan import plan_goto, plan_hold
from controller.autopilot.modes.base import ModeError, PlannedMode
from controller.model.enums import Mode, Result

__all__ = ["Hold", "Reposition"]


@dataclass(frozen=True)
class Reposition:
    """Where to go (NED about home, m; NaN: keep that coordinate), how fast (m/s, <= 0 or NaN: ``MPC_XY_CRUISE``)
    and facing where (rad; NaN: ``MPC_YAW_MODE``'s heading for the leg)."""

    target_ned: tuple[float, float, float]
    speed: float = math.nan
    yaw: float = math.nan
    from_ground: bool = False  # resting on the ground: climb vertically to the target's altitude first


class Hold(PlannedMode):
    """A C^4 brake from the reference in force (``MPC_ACC_HOR``, ``MPC_YAWRAUTO_MAX``), then at rest;
    with a :class:`Reposition`, the go-to leg from the reference in force and then at rest there."""

    mode = Mode.HOLD

    def activate(self, t, ref, params=None) -> None:
        if params is None:
            self.fly(plan_hold(t, ref, self.ctx.settings))
            return
        target = tuple(params.target_ned)
        if len(target) != 3 or any(math.isinf(v) for v in target) or math.isinf(params.yaw) or math.isinf(params.speed):
            raise ModeError(Result.INVALID, "go-to: infinite coordinate, yaw or speed")
        lim = self.ctx.capability.limits
        n, e, d = (ref[i] if math.isnan(v) else v for i, v in enumerate(target))
        if math.hypot(n, e) > lim.max_range_m:
            raise ModeError(Result.INVALID, f"go-to: {math.hypot(n, e):.0f} m from home, at most {lim.max_range_m:.0f} m")
        if not (-lim.max_altitude_m <= d < 0.0):
            raise ModeError(Result.INVALID, f"go-to: altitude {-d:.1f} m outside (0, {lim.max_altitude_m:g}] above home")
        self.fly(plan_goto(t, ref, (n, e, d), params.yaw, params.speed, self.ctx.settings, params.from_ground))
        self.target_ned = (float(n), float(e), float(d))
