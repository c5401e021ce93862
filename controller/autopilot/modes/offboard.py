"""OFFBOARD (PX4's offboard, main mode 6): fly the setpoints a ground program streams.

Attitude setpoints (:class:`~controller.transport.wire.AttitudeSetpointMsg`,
SET_ATTITUDE_TARGET) go straight into the control law's rotational loop
(:meth:`controller.laws.base.Controller.update_attitude`): a quaternion (as
an MRP) with the body rates fed forward, or body rates alone (the attitude
they integrate to, from the one in force); the collective thrust normalised
as PX4 takes it, ``MPC_THR_HOVER`` (0.5) being the nominal hover.

Setpoints arrive as :class:`~controller.transport.wire.OffboardSetpointMsg`
(NED about home, the link has resolved MAVLink's frames and refused the type
masks PX4 refuses); per axis a position (with its velocity and acceleration
fed forward when given), else a velocity (with its acceleration), else an
acceleration; a heading (with its rate) or a yaw rate. They become a reference
smooth to snap through :class:`controller.trajectory.shaper.Shaper`
(speed ``MPC_XY_VEL_MAX``, acceleration ``MPC_ACC_HOR``). A stream of
positions without velocities (MAVSDK's ``set_position_ned`` in a loop) has
its velocity and acceleration estimated from the last setpoints, so a
streamed circle is flown without the filter's lag; a jump (a single step)
is recognised by the speed it would imply and shaped as a step.

As PX4: the switch is accepted only while setpoints stream (the last one
received within 0.5 s, PX4's "at least 2 Hz"); no setpoint for
``COM_OF_LOSS_T`` s (1 s) -> ``COM_OBL_RC_ACT`` (0 position mode, which
without sticks holds; 3 return; 4 land; 5 hold) with a STATUSTEXT.
"""

from __future__ import annotations

import math

import numpy as np

from controller.autopilot.modes.base import FlightMode, ModeError, Transition, state_reference
from controller.laws.desired_attitude import g_mul
from controller.math.mrp import shadow
from controller.model.enums import Mode, Result, Severity
from controller.model.state import SIGMA
from controller.transport.wire import AttitudeSetpointMsg, OffboardSetpointMsg
from controller.trajectory.shaper import ACCELERATION, POSITION, VELOCITY, Shaper

__all__ = ["Offboard", "STREAM_PERIOD_S"]

STREAM_PERIOD_S = 0.5  # s: setpoints at least this often (2 Hz) count as a stream
_LOSS = {0: Mode.POSITION, 3: Mode.RTL, 4: Mode.LAND, 5: Mode.HOLD}


def _nan3(v) -> np.ndarray:
    return np.asarray(v, dtype=float).reshape(3)


class Offboard(FlightMode):
    """Streamed setpoints to a reference (module docstring)."""

    mode = Mode.OFFBOARD  # from the ground too, armed (MAVSDK's offboard examples start there)

    def activate(self, t, ref, params: None = None) -> None:
        ctx = self.ctx
        if ctx.offboard is None or not ctx.offboard.fresh(t, STREAM_PERIOD_S):
            raise ModeError(Result.DENIED, "offboard: no setpoint stream (send setpoints at 2 Hz or more first)")
        s = ctx.settings
        self.shaper = Shaper(t, ref, speed_max=s.max_speed, acc_max=s.acc_max, yaw_rate_max=s.yaw_rate_max)
        self.setpoint: OffboardSetpointMsg | None = None
        self._applied_t = -math.inf
        self._stream: tuple[np.ndarray, float] | None = None  # (velocity, time) of a stream of positions
        self._integrate = False  # body rates alone: the attitude integrated from the one in force
        self._att_t = t  # s, when the attitude setpoint was last integrated
        self._apply()

    @property
    def trajectory(self):
        return self.shaper

    def _rates(self, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Velocity and acceleration of a stream of positions, from the last setpoints (zeros for a step)."""
        ctx, vmax = self.ctx, self.ctx.settings.max_speed
        prev, now = ctx.offboard_prev, ctx.offboard
        zero = np.zeros(3)
        dt = now.t - prev.t if prev is not None else 0.0
        if (prev is None or not isinstance(prev.value, OffboardSetpointMsg) or not 0.0 < dt <= STREAM_PERIOD_S
                or not np.all(np.isfinite(prev.value.pos_ned))):
            self._stream = None
            return zero, zero
        v = (pos - _nan3(prev.value.pos_ned)) / dt
        if np.linalg.norm(v) > vmax:  # not a path: a jump to somewhere else
            self._stream = None
            return zero, zero
        last = self._stream
        a = (v - last[0]) / dt if last is not None and last[1] < now.t else zero
        a = a if np.linalg.norm(a) <= ctx.settings.acc_max else zero
        self._stream = (v, now.t)
        return v, a

    def _apply(self) -> None:
        ctx = self.ctx
        sp = ctx.offboard.value
        self._applied_t = ctx.offboard.t
        if isinstance(sp, AttitudeSetpointMsg):
            self._attitude(sp)
            return
        if self.attitude_setpoint is not None:  # back from attitude control: start from where the vehicle is
            self.attitude_setpoint = None
            self.shaper = Shaper(ctx.t, state_reference(ctx.x, moving=True), speed_max=ctx.settings.max_speed,
                                 acc_max=ctx.settings.acc_max, yaw_rate_max=ctx.settings.yaw_rate_max)
        pos, vel, acc = _nan3(sp.pos_ned), _nan3(sp.vel_ned), _nan3(sp.acc_ned)
        kind = np.where(np.isfinite(pos), POSITION, np.where(np.isfinite(vel), VELOCITY,
                                                              np.where(np.isfinite(acc), ACCELERATION, VELOCITY)))
        if np.all(np.isfinite(pos)) and not np.any(np.isfinite(vel)):
            ev, ea = self._rates(pos)
        else:
            self._stream = None
            ev, ea = np.zeros(3), np.zeros(3)
        target = np.where(kind == POSITION, pos, np.where(kind == VELOCITY, np.nan_to_num(vel), np.nan_to_num(acc)))
        v_ff = np.where(np.isfinite(vel), vel, ev)
        a_ff = np.where(np.isfinite(acc), acc, ea)
        if math.isfinite(sp.yaw):
            yaw = dict(yaw=sp.yaw, yaw_rate=sp.yaw_rate if math.isfinite(sp.yaw_rate) else 0.0)
        else:
            yaw = dict(yaw=None, yaw_rate=sp.yaw_rate if math.isfinite(sp.yaw_rate) else 0.0)
        self.shaper.set_target(kind, target, np.where(kind == ACCELERATION, 0.0, v_ff),
                               np.where(kind == ACCELERATION, 0.0, a_ff), **yaw)
        self.setpoint = sp

    def _attitude(self, sp: AttitudeSetpointMsg) -> None:
        """An attitude setpoint: the MRP given (rates fed forward), or rates integrated from the one in force."""
        ctx = self.ctx
        thrust = sp.thrust / ctx.settings.hover_thrust * ctx.hover_thrust_n
        rates = np.nan_to_num(np.asarray(sp.rates_body, dtype=float))
        if np.all(np.isfinite(sp.sigma)):
            sigma = shadow(np.asarray(sp.sigma, dtype=float))
            self._integrate = False
        else:
            prev = self.attitude_setpoint
            sigma = prev[0] if prev is not None else np.array(ctx.x[SIGMA])
            self._integrate = True
        self.attitude_setpoint = (sigma, rates, thrust)

    def update(self, t: float, on_ground: bool) -> Transition | None:
        ctx = self.ctx
        att = self.attitude_setpoint
        if att is not None and self._integrate:  # rates only: sigma_d_dot = G(sigma_d) omega_d over the step
            h = t - self._att_t
            sigma = shadow(att[0] + h * g_mul(att[0], att[1])) if h > 0 else att[0]
            self.attitude_setpoint = (sigma, att[1], att[2])
        self._att_t = t
        if ctx.offboard.t > self._applied_t:
            self._apply()
        if not ctx.offboard.fresh(t, ctx.settings.offboard_loss_s):
            action = _LOSS.get(int(ctx.settings.offboard_loss_action), Mode.HOLD)
            ctx.event(Severity.WARNING, f"offboard setpoints lost for {ctx.settings.offboard_loss_s:g} s: "
                      f"{action.name.lower()}")
            if action == Mode.POSITION and not ctx.sticks_fresh():
                action = Mode.HOLD  # position mode without sticks holds, as PX4 falls back
            return Transition(action, why="offboard lost")
        return None
