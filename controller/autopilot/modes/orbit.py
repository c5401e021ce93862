"""ORBIT (PX4's orbit, main mode POSCTL, sub mode ORBIT): join a circle smoothly and circle until told otherwise.

MAV_CMD_DO_ORBIT's parameters: a signed radius (> 0 clockwise seen from
above), the tangential speed, the yaw behaviour (MAV_ORBIT_YAW_BEHAVIOUR),
the centre and the altitude; NaN keeps the orbit's own value when already
orbiting, or takes the default: the centre where the vehicle is, its
altitude, PX4's 1 m/s, the front to the centre (PX4's ``MC_ORBIT_YAW_MOD``
0), and as radius the distance to the centre (PX4's default of 1 m would put
a given centre's circle nowhere near the vehicle; departure, one line).

The join is one degree-9 piece from the reference in force to the circle's
state (position .. snap and yaw), entered ahead of the point nearest the
vehicle by the arc it covers while it gathers the orbit's speed, so there is
no step and a vehicle at rest on the circle accelerates along it; the heading
turns to the circle's meanwhile (:meth:`Orbit._entry`). The circle
is Hermite pieces through the exact circle's states 1/16 of a turn apart,
two turns ahead, extended as the vehicle goes round. The speed is bounded
so the centripetal acceleration stays within ``MPC_ACC_HOR``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.autopilot.flightplan import FlightPlan, bearing, start_from, within_envelope
from controller.autopilot.modes.base import FlightMode, ModeError
from controller.model.enums import Mode, Result, Severity
from controller.model.state import REF_YAW
from controller.trajectory.hermite import DERIVS, circle_states, hermite_pieces, within_limits
from controller.trajectory.min_snap import NCOL, PiecewisePolynomial, line

__all__ = ["Orbit", "OrbitRequest", "YawBehaviour", "MIN_RADIUS_M", "MAX_RADIUS_M", "DEFAULT_SPEED"]

MIN_RADIUS_M = 1.0  # m
MAX_RADIUS_M = 1000.0  # m, PX4's MC_ORBIT_RAD_MAX
DEFAULT_SPEED = 1.0  # m/s, PX4's default tangential speed
KNOTS_PER_TURN = 16
TURNS_AHEAD = 2


def _fade(u: np.ndarray) -> np.ndarray:
    """``1 - s(u)`` for the quintic smoothstep ``s`` (0 to 1 over ``u`` in [0, 1], its first two derivatives 0 at
    both ends), with its first four derivatives in ``u``: (len(u), 5); 1, 0, ... before, 0 after."""
    u = np.asarray(u, dtype=float)
    c = np.clip(u, 0.0, 1.0)
    inside = ((u > 0.0) & (u < 1.0)).astype(float)
    out = np.zeros((len(u), 5))
    out[:, 0] = 1.0 - (10.0 * c**3 - 15.0 * c**4 + 6.0 * c**5)
    out[:, 1] = -(30.0 * c**2 - 60.0 * c**3 + 30.0 * c**4) * inside
    out[:, 2] = -(60.0 * c - 180.0 * c**2 + 120.0 * c**3) * inside
    out[:, 3] = -(60.0 - 360.0 * c + 360.0 * c**2) * inside
    out[:, 4] = -(-360.0 + 720.0 * c) * inside
    return out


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
        self._join(t, ref, params, prev=None)

    def apply(self, t, ref, params: OrbitRequest | None) -> None:
        """A new DO_ORBIT while orbiting: NaN keeps this orbit's own value."""
        self._join(t, ref, params, prev=self)

    def _join(self, t, ref, params: OrbitRequest | None, prev: "Orbit | None") -> None:
        p = params if params is not None else OrbitRequest()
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
        near = bearing((cn, ce), ref[0:3])
        if near is None:
            near = float(ref[REF_YAW])
        self._yaw_const = float(ref[REF_YAW])
        start = np.zeros((DERIVS, NCOL))
        start[:, :3] = np.asarray(ref[0:15]).reshape(5, 3)
        start[0:3, 3] = ref[15:18]
        best = self._onto_circle(t, start, ref, near)
        yaw_from, t_join = float(start[0, 3]), t  # the heading and time the join onto the circle starts from
        if best is None:
            # a far circle, or a start still climbing or landing, would carry the join out of the box of where it
            # starts, stops and enters (once: an orbit 2 s into a takeoff dived into the ground): brake, fly the
            # straight line to the circle's nearest point keeping the heading, and join from rest there (PX4
            # approaches the circle first)
            legs, t1, pos, yaw = start_from(t, ref, s)
            near_pos = self._entry(near, yaw, 0.0)[0, 0:3]
            legs.append(line(t1, pos, near_pos, s.cruise_speed, s.acc_max, yaw, yaw, s.yaw_rate_max,
                             speed_up=s.auto_up, speed_down=s.auto_down, jerk_max=s.jerk_max))
            approach = PiecewisePolynomial.concat(legs)
            t2 = approach.duration
            rest = np.zeros((DERIVS, NCOL))
            rest[0, 0:3], rest[0, 3] = near_pos, yaw
            rest_ref = np.zeros_like(np.asarray(ref, dtype=float))
            rest_ref[0:3], rest_ref[REF_YAW] = near_pos, yaw
            theta0, entry, last, T2 = self._onto_circle(t2, rest, rest_ref, near, any_box=True)
            best = (theta0, entry, PiecewisePolynomial.concat([approach, last]), t2 + T2 - t)
            yaw_from, t_join = yaw, t2
        theta0, entry, piece, T = best
        self._entry(theta0, yaw_from, t + T - t_join)  # the chosen entry's heading fade in force
        self.t_circle = t + T
        self._build(self.t_circle, theta0, piece)

    def _onto_circle(self, t: float, start: np.ndarray, ref, near: float, any_box: bool = False):
        """The shortest join from ``start`` (the reference ``ref``) onto the circle: ``(theta, entry, piece, T)``.

        The circle is entered ahead of its nearest point ``near`` by the arc the vehicle covers while it
        reaches the orbit's speed along it, ``(v0 + v) T / 2`` for a join of ``T`` s from a speed ``v0``
        along the circle, so a start at rest on the circle accelerates along it, as PX4's orbit does, instead
        of swinging back to gather speed. The heading turns to the circle's meanwhile (:meth:`_entry`). The
        first ``T`` whose speed, acceleration and yaw rate keep within the limits and whose path keeps
        inside the box of start, stop and entry; None when there is none (``any_box``: the limits alone
        decide, the longest ``T`` at worst).
        """
        s = self.ctx.settings
        speed = abs(self.rate) * abs(self.radius)
        tangent = np.array([-math.sin(near), math.cos(near)]) * math.copysign(1.0, self.rate)  # (n, e) going round
        v0 = max(float(np.dot(start[1, 0:2], tangent)), 0.0)
        v_lim = max(speed, s.cruise_speed, float(np.linalg.norm(start[1, :3])))
        a_lim = max(s.acc_max, float(np.linalg.norm(start[2, :3])))
        y_lim = max(s.yaw_rate_max, abs(float(start[1, 3]))) + abs(self.rate)
        for T in np.geomspace(0.3, 30.0, 48):
            arc = min(0.5 * (v0 + speed) * T, 0.5 * math.pi * abs(self.radius))
            theta = near + math.copysign(arc / abs(self.radius), self.rate)
            entry = self._entry(theta, float(start[0, 3]), T)
            piece = hermite_pieces([t, t + T], np.stack([start, entry]))
            if within_limits(piece, t, T, v_lim, a_lim, y_lim) and (
                    any_box or within_envelope(piece, t, t + T, ref, entry[0, 0:3], s.acc_max)):
                return theta, entry, piece, float(T)
        return (theta, entry, piece, float(T)) if any_box else None

    def _entry(self, theta: float, yaw_from: float, tau: float) -> np.ndarray:
        """The circle's state (position .. snap and yaw) at ``theta``, reached ``tau`` s after the join starts at
        the heading ``yaw_from`` (rad); sets the circle's heading from there on.

        Facing the centre or along the circle, the heading is the circle's (unwrapped to within half a turn
        of ``yaw_from``) plus an offset from ``yaw_from`` that fades out smoothly (a quintic) over the time
        MPC_YAWRAUTO_MAX needs for it, counted from the join's start: the vehicle turns to face the centre
        while it gathers speed, as PX4's orbit turns its heading setpoint at once (PX4's attitude loop,
        MC_YAWRATE_MAX, does the turning; here the reference does, within the auto yaw rate).
        """
        self._theta0, self._yaw0, self._yaw_delta, self._tau0 = theta, None, 0.0, tau
        base = float(self._states([theta])[0][0, 3])
        self._yaw0 = yaw_from + math.remainder(base - yaw_from, 2.0 * math.pi)
        if self.yaw_behaviour in (YawBehaviour.FRONT_TO_CENTER, YawBehaviour.FRONT_TANGENT):
            self._yaw_delta = yaw_from - self._yaw0
            self._yaw_T = max(1.875 * abs(self._yaw_delta) / self.ctx.settings.yaw_rate_max, 1e-3)
        return self._states([theta])[0]

    def _states(self, theta) -> np.ndarray:
        theta = np.asarray(theta, dtype=float)
        yb = self.yaw_behaviour
        facing = yb in (YawBehaviour.FRONT_TO_CENTER, YawBehaviour.FRONT_TANGENT)
        if facing:
            off = math.pi if yb == YawBehaviour.FRONT_TO_CENTER else math.copysign(math.pi / 2.0, self.rate)
            yaw0 = self._yaw0 if self._yaw0 is not None else theta[0] + off
            yaw = yaw0 + (theta - self._theta0)
            yaw_rate = self.rate
        else:
            yaw = np.full(len(theta), self._yaw_const)
            yaw_rate = 0.0
        out = circle_states(theta, self.center_ne, self.down, abs(self.radius), self.rate, yaw, yaw_rate)
        if facing and self._yaw_delta:
            T = self._yaw_T
            u = (self._tau0 + (theta - self._theta0) / self.rate) / T
            fade = _fade(u)  # (len, 5): 1 - smoothstep and its derivatives in u
            for k in range(DERIVS):
                out[:, k, 3] += self._yaw_delta * fade[:, k] / T ** k
        return out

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
