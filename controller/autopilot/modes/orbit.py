"""ORBIT (PX4's orbit, main mode POSCTL, sub mode ORBIT): join a circle smoothly and circle until told otherwise.

MAV_CMD_DO_ORBIT's parameters: a signed radius (> 0 clockwise seen from
above), the tangential speed, the yaw behaviour (MAV_ORBIT_YAW_BEHAVIOUR),
the centre and the altitude; NaN keeps the orbit's own value when already
orbiting, or takes the default: the centre where the vehicle is, its
altitude, PX4's 1 m/s, the front to the centre (PX4's ``MC_ORBIT_YAW_MOD``
0), and as radius the distance to the centre (PX4's default of 1 m would put
a given centre's circle nowhere near the vehicle; departure, one line).

The join is one degree-9 piece from the reference in force to the circle's
state (position .. snap and yaw) at the point nearest the vehicle
(:func:`controller.trajectory.hermite.join`), so there is no step; the circle
is Hermite pieces through the exact circle's states 1/16 of a turn apart,
two turns ahead, extended as the vehicle goes round. The speed is bounded
so the centripetal acceleration stays within ``MPC_ACC_HOR``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.autopilot.flightplan import FlightPlan, bearing
from controller.autopilot.modes.base import FlightMode, ModeError
from controller.model.enums import Mode, Result, Severity
from controller.trajectory.hermite import DERIVS, circle_states, hermite_pieces, join
from controller.trajectory.min_snap import NCOL, PiecewisePolynomial

__all__ = ["Orbit", "OrbitRequest", "YawBehaviour", "MIN_RADIUS_M", "MAX_RADIUS_M", "DEFAULT_SPEED"]

MIN_RADIUS_M = 1.0  # m
MAX_RADIUS_M = 1000.0  # m, PX4's MC_ORBIT_RAD_MAX
DEFAULT_SPEED = 1.0  # m/s, PX4's default tangential speed
KNOTS_PER_TURN = 16
TURNS_AHEAD = 2


class YawBehaviour:
    """MAV_ORBIT_YAW_BEHAVIOUR."""

    FRONT_TO_CENTER = 0
    INITIAL_HEADING = 1
    UNCONTROLLED = 2
    FRONT_TANGENT = 3
    RC_CONTROLLED = 4
    UNCHANGED = 5


@dataclass(frozen=True)
class OrbitRequest:
    """DO_ORBIT in NED about home (NaN: see the module docstring)."""

    radius: float = math.nan  # m, > 0 clockwise
    speed: float = math.nan  # m/s
    yaw_behaviour: float = math.nan
    center_ne: tuple[float, float] = (math.nan, math.nan)  # m
    down: float = math.nan  # m


class Orbit(FlightMode):
    """Circle a point (module docstring). Attributes once active: ``center_ne``, ``down``, ``radius`` (signed), ``speed``."""

    mode = Mode.ORBIT

    def activate(self, t, ref, params: OrbitRequest | None = None) -> None:
        p = params if params is not None else OrbitRequest()
        prev = self if hasattr(self, "center_ne") else None  # apply(): a new DO_ORBIT while orbiting
        values = (p.radius, p.speed, p.yaw_behaviour, *p.center_ne, p.down)
        if any(math.isinf(v) for v in values):
            raise ModeError(Result.INVALID, "orbit: infinite parameter")
        cn = p.center_ne[0] if math.isfinite(p.center_ne[0]) else (prev.center_ne[0] if prev else float(ref[0]))
        ce = p.center_ne[1] if math.isfinite(p.center_ne[1]) else (prev.center_ne[1] if prev else float(ref[1]))
        down = p.down if math.isfinite(p.down) else (prev.down if prev else float(ref[2]))
        lim = self.ctx.capability.limits
        if math.hypot(cn, ce) > lim.max_range_m:
            raise ModeError(Result.INVALID, f"orbit: centre {math.hypot(cn, ce):.0f} m from home, at most "
                            f"{lim.max_range_m:.0f} m")
        if not (-lim.max_altitude_m <= down < 0.0):
            raise ModeError(Result.INVALID, f"orbit: altitude {-down:.1f} m outside (0, {lim.max_altitude_m:g}] m")
        if math.isfinite(p.radius):
            radius = p.radius
        elif prev is not None:
            radius = prev.radius
        else:
            radius = max(MIN_RADIUS_M, math.hypot(ref[0] - cn, ref[1] - ce))
        if not MIN_RADIUS_M <= abs(radius) <= MAX_RADIUS_M:
            raise ModeError(Result.INVALID, f"orbit: radius {abs(radius):g} m outside [{MIN_RADIUS_M:g}, "
                            f"{MAX_RADIUS_M:g}] m")
        s = self.ctx.settings
        speed = p.speed if math.isfinite(p.speed) else (prev.speed if prev else DEFAULT_SPEED)
        if not speed > 0:
            raise ModeError(Result.INVALID, f"orbit: speed {speed:g} m/s must be positive")
        limit = min(s.max_speed, math.sqrt(0.9 * s.acc_max * abs(radius)))
        if speed > limit:
            self.ctx.event(Severity.WARNING, f"orbit: {speed:g} m/s limited to {limit:.2f} m/s")
            speed = limit
        yb = p.yaw_behaviour
        if not math.isfinite(yb) or int(yb) == YawBehaviour.UNCHANGED:
            yb = prev.yaw_behaviour if prev else YawBehaviour.FRONT_TO_CENTER
        if int(yb) != yb or not 0 <= yb <= YawBehaviour.UNCHANGED:
            raise ModeError(Result.INVALID, f"orbit: yaw behaviour {yb:g} unknown")
        self.center_ne, self.down, self.radius, self.speed, self.yaw_behaviour = (cn, ce), down, radius, speed, int(yb)
        self.rate = math.copysign(speed / abs(radius), radius)  # rad/s, d(theta)/dt
        theta0 = bearing((cn, ce), ref[0:3])
        if theta0 is None:
            theta0 = float(ref[15])
        self._yaw_const = float(ref[15])
        self._theta0 = theta0
        self.__dict__.pop("_yaw0", None)
        entry = self._states([theta0])[0]
        start = np.zeros((DERIVS, NCOL))
        start[:, :3] = np.asarray(ref[0:15]).reshape(5, 3)
        start[0:3, 3] = ref[15:18]
        entry[0, 3] = float(ref[15]) + math.remainder(entry[0, 3] - float(ref[15]), 2.0 * math.pi)
        self._yaw0 = entry[0, 3]  # the (unwrapped) yaw at the entry
        piece, T = join(t, start, entry, max(speed, s.cruise_speed), s.acc_max, s.yaw_rate_max)
        self.t_circle = t + T
        self._build(self.t_circle, theta0, piece)

    def _states(self, theta) -> np.ndarray:
        theta = np.asarray(theta, dtype=float)
        yb = self.yaw_behaviour
        if yb in (YawBehaviour.FRONT_TO_CENTER, YawBehaviour.FRONT_TANGENT):
            off = math.pi if yb == YawBehaviour.FRONT_TO_CENTER else math.copysign(math.pi / 2.0, self.rate)
            yaw0 = getattr(self, "_yaw0", theta[0] + off)
            yaw = yaw0 + (theta - self._theta0)
            yaw_rate = self.rate
        else:
            yaw = np.full(len(theta), self._yaw_const)
            yaw_rate = 0.0
        return circle_states(theta, self.center_ne, self.down, abs(self.radius), self.rate, yaw, yaw_rate)

    def _build(self, t_from: float, theta_from: float, before: PiecewisePolynomial | None = None) -> None:
        """Pieces for TURNS_AHEAD turns from ``theta_from`` at ``t_from`` (after ``before``, the join)."""
        n = KNOTS_PER_TURN * TURNS_AHEAD
        dtheta = math.copysign(2.0 * math.pi / KNOTS_PER_TURN, self.rate)
        theta = theta_from + dtheta * np.arange(n + 1)
        times = t_from + np.arange(n + 1) * abs(dtheta / self.rate)
        circle = hermite_pieces(times, self._states(theta))
        self._trajectory = PiecewisePolynomial.concat([before, circle]) if before is not None else circle
        self._knot_t, self._knot_theta = times, theta
        self._extend_at = times[KNOTS_PER_TURN]  # one turn on: build the next ones

    @property
    def trajectory(self):
        return self._trajectory

    @property
    def target_ned(self):
        return (self.center_ne[0], self.center_ne[1], self.down)

    @property
    def orbit_radius(self) -> float:
        return self.radius

    @property
    def plan(self) -> FlightPlan:  # the manager's view of what is flown
        return FlightPlan(self._trajectory, (), self.t_circle, math.inf, False)

    def update(self, t: float, on_ground: bool):
        if t >= self._extend_at:
            k = int(np.searchsorted(self._knot_t, t, side="right")) - 1
            self._build(float(self._knot_t[k]), float(self._knot_theta[k]))
        return None
