"""POSITION and ALTITUDE (PX4's POSCTL 3/0 and ALTCTL 2/0): a ground station's sticks (MANUAL_CONTROL) fly the vehicle.

As in PX4's position mode: the sticks are velocity setpoints in the heading
frame, forward/right up to ``MPC_VEL_MANUAL``, the throttle stick climbs up
to ``MPC_Z_VEL_MAX_UP`` and descends up to ``MPC_Z_VEL_MAX_DN``, the yaw
stick turns up to ``MPC_MAN_Y_MAX``; inside ``MPC_HOLD_DZ`` a stick is
centred; centred sticks bring the vehicle to rest and it holds that
position (the law holds a position against the wind, as PX4's does).

ALTITUDE differs horizontally: the sticks set an acceleration (up to
``MPC_ACC_HOR``) rather than a velocity, and centred sticks do not stop
the vehicle but let the reference coast, its speed decaying with a 2 s time
constant (PX4's altitude mode commands a tilt and drifts; a law that tracks a
reference cannot drift unasked, so this is the nearest behaviour; departure).

The sticks become a reference smooth to snap through
:class:`controller.trajectory.shaper.Shaper`. No MANUAL_CONTROL for
``COM_RC_LOSS_T`` s -> ``NAV_RCL_ACT`` (hold by default) with a STATUSTEXT.
Entering either mode needs a MANUAL_CONTROL received within that time, as
PX4 refuses position mode without a manual control input.
"""

from __future__ import annotations

import math

import numpy as np

from controller.autopilot.modes.base import FlightMode, ModeError, Transition, state_reference
from controller.autopilot.settings import failsafe_mode
from controller.model.enums import Mode, Result, Severity
from controller.trajectory.shaper import ACCELERATION, VELOCITY, Shaper

__all__ = ["Position", "Altitude"]

_COAST_S = 2.0  # s, ALTITUDE: the speed's decay time constant with centred sticks


def _dead(v: float, dz: float) -> float:
    """A stick with its dead zone taken out, rescaled so full stick is still 1."""
    if abs(v) <= dz:
        return 0.0
    return math.copysign((abs(v) - dz) / (1.0 - dz), v) if dz < 1.0 else 0.0


class Position(FlightMode):
    """Velocity sticks, position held when centred (module docstring)."""

    mode = Mode.POSITION

    def activate(self, t, ref, params: None = None) -> None:
        ctx = self.ctx
        if not ctx.sticks_fresh():
            raise ModeError(Result.DENIED, "no manual control input (send MANUAL_CONTROL first)")
        self._start(t, ref)
        self._applied_t = -math.inf
        self._up = 0.0
        self._apply(t)

    def _start(self, t: float, ref) -> None:
        s = self.ctx.settings
        self.shaper = Shaper(t, ref, speed_max=max(s.manual_speed, s.manual_up), acc_max=s.acc_max,
                             yaw_rate_max=s.manual_yaw_rate)

    @property
    def trajectory(self):
        return self.shaper

    def _apply(self, t: float) -> None:
        """Turn the latest sticks into the shaper's targets (once per new MANUAL_CONTROL)."""
        ctx, s = self.ctx, self.ctx.settings
        m = ctx.sticks.value
        self._applied_t = ctx.sticks.t
        fwd, right = _dead(m.x, s.stick_deadzone), _dead(m.y, s.stick_deadzone)
        up, turn = _dead(m.z, s.stick_deadzone), _dead(m.r, s.stick_deadzone)
        self._up = up
        yaw = float(self.shaper.yz[0])
        c, sn = math.cos(yaw), math.sin(yaw)
        vd = -up * (s.manual_up if up > 0 else s.manual_down)
        self._targets(fwd, right, vd, turn, c, sn)

    def _targets(self, fwd: float, right: float, vd: float, turn: float, c: float, sn: float) -> None:
        """Sticks (dead zones out) to targets: here velocities in the heading frame, rotated to NED."""
        s = self.ctx.settings
        vn, ve = s.manual_speed * (c * fwd - sn * right), s.manual_speed * (sn * fwd + c * right)
        self.shaper.set_target(VELOCITY, (vn, ve, vd), yaw_rate=turn * s.manual_yaw_rate)

    def update(self, t: float, on_ground: bool) -> Transition | None:
        ctx = self.ctx
        if on_ground and self._up <= 0.0 and ctx.x is not None:
            # touching the ground with no climb asked: the reference rests where the vehicle is (PX4's position
            # controller drops horizontal control and thrust while maybe landed), so the law does not fight the
            # ground (a reference running on under it made a thrust spike that threw the vehicle up) and the land
            # detector sees the touchdown
            self._start(t, state_reference(ctx.x))
            self._applied_t = -math.inf
        if ctx.sticks.t > self._applied_t:
            self._apply(t)
        if not ctx.sticks_fresh():
            action = failsafe_mode("NAV_RCL_ACT", ctx.settings.manual_loss_action) or Mode.HOLD
            ctx.event(Severity.WARNING, f"manual control lost for {ctx.settings.manual_loss_s:g} s: "
                      f"{action.name.lower()}")
            return Transition(action, why="manual control lost")
        return None


class Altitude(Position):
    """Acceleration sticks, altitude held when centred, the horizontal speed coasting down (module docstring)."""

    mode = Mode.ALTITUDE

    def _targets(self, fwd: float, right: float, vd: float, turn: float, c: float, sn: float) -> None:
        s = self.ctx.settings
        an, ae = s.acc_max * (c * fwd - sn * right), s.acc_max * (sn * fwd + c * right)
        z = self.shaper.z
        if an == 0.0 and ae == 0.0:  # coast: a drag-like deceleration of the reference's own speed
            an, ae = -z[1, 0] / _COAST_S, -z[1, 1] / _COAST_S
        # vertical: hold or climb at the stick's rate, as an acceleration towards that rate
        ad = (vd - z[1, 2]) * 2.0
        self.shaper.set_target(ACCELERATION, np.clip((an, ae, ad), -s.acc_max, s.acc_max), yaw_rate=turn * s.manual_yaw_rate)

    def update(self, t: float, on_ground: bool) -> Transition | None:
        done = super().update(t, on_ground)
        if done is None:
            self._apply(t)  # the coast and the vertical hold act on the reference's own speed: every step
        return done
