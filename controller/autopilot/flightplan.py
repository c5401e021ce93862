"""Flight plans: a reference from the reference in force, and what happens along it.

Every flying mode that is not a stream of setpoints flies a :class:`FlightPlan`:
a :class:`~controller.trajectory.min_snap.PiecewisePolynomial` reference
continuous up to snap from the reference in force (so a mode change puts no
step on the control law), the time it ends, whether it lands, and, for a
mission, when each item is reached. The plans of the single-purpose modes
live here (hold, takeoff, land, go-to, return, orbit); a mission's is
:func:`controller.autopilot.mission.plan.plan_mission`.

Speeds and accelerations are PX4's parameters (:mod:`controller.autopilot.settings`):
horizontal legs at ``MPC_XY_CRUISE`` (never above ``MPC_XY_VEL_MAX``), every
leg within ``MPC_ACC_HOR`` and ``MPC_YAWRAUTO_MAX``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.autopilot.settings import FlightSettings, YawMode
from controller.model.state import REF_DERIVATIVES, REF_POS, REF_VEL, REF_YAW, REF_YAW_DERIVATIVES
from controller.trajectory.min_snap import MinSnap, PiecewisePolynomial, brake, climb, descent, line

__all__ = ["ItemTiming", "FlightPlan", "is_moving", "peaks", "start_from", "finish", "plan_hold", "plan_takeoff",
           "plan_land", "plan_goto", "plan_return", "within_envelope", "ENVELOPE_MARGIN_M", "SAME_POINT_M",
           "HOLD_FLOOR_M"]

SAME_POINT_M = 1e-3  # m: closer than this, two targets are one point
HOLD_FLOOR_M = 1.0  # m above home: a hold braking a descent stops no lower (plan_hold)


@dataclass(frozen=True)
class ItemTiming:
    """When a mission item is reached and done (s, simulated; ``inf``: at touchdown)."""

    index: int  # position in Mission.items
    seq: int  # MAVLink seq
    t_reached: float  # s
    t_done: float  # s, when the current item moves on (>= t_reached)


@dataclass(frozen=True)
class FlightPlan:
    """A reference from ``t_start`` and what happens along it.

    ``t_end``: when the motion ends (the reference holds still after it; ``inf``:
    it holds there until told otherwise) or, when ``lands``, when the final
    descent begins (it ends at touchdown). ``then``: the mode that follows the
    end (a mission's RETURN_TO_LAUNCH), None for the mode's own choice.
    """

    trajectory: PiecewisePolynomial
    timeline: tuple[ItemTiming, ...] = ()
    t_start: float = 0.0  # s
    t_end: float = 0.0  # s
    lands: bool = False
    peak_speed: float = 0.0  # m/s, sampled
    peak_acc: float = 0.0  # m/s^2, sampled
    then: object = None  # a controller.model.enums.Mode, or None
    phases: tuple[tuple[str, float], ...] = ()  # (name, start s): the parts of the plan, in time order


def is_moving(ref: np.ndarray, tol: float = 1e-9) -> bool:
    """True when any derivative of the reference (18,) is nonzero."""
    return bool(np.any(np.abs(ref[REF_DERIVATIVES]) > tol) or np.any(np.abs(ref[REF_YAW_DERIVATIVES]) > tol))


def peaks(traj: PiecewisePolynomial, t0: float, t1: float) -> tuple[float, float]:
    if not t1 > t0:
        return 0.0, 0.0
    r = traj.sample_many(np.linspace(t0, t1, max(200, int((t1 - t0) * 50))))
    return float(np.linalg.norm(r[:, 3:6], axis=1).max()), float(np.linalg.norm(r[:, 6:9], axis=1).max())


def start_from(t0: float, ref: np.ndarray, s: FlightSettings,
               floor_d: float | None = None) -> tuple[list, float, np.ndarray, float]:
    """Legs that bring the reference to rest (a brake when it moves; given ``floor_d``, m down, a descent
    stops on its own and climbs back to it at ``MPC_TKO_SPEED``: :func:`~controller.trajectory.min_snap.brake`),
    and the rest state."""
    ref = np.asarray(ref, dtype=float)
    if is_moving(ref):
        b = brake(t0, ref, s.acc_max, s.yaw_rate_max, floor_d, s.climb_speed)
        end = b.end_value()
        return [b], b.duration, end[REF_POS].copy(), float(end[REF_YAW])
    return [], t0, ref[REF_POS].copy(), float(ref[REF_YAW])


def finish(legs, timeline, t0, t_end, lands, then=None, phases=()) -> FlightPlan:
    traj = PiecewisePolynomial.concat(legs)
    t_peak = t_end if math.isfinite(t_end) else traj.duration
    vmax, amax = peaks(traj, t0, t_peak + (5.0 if lands else 0.0))
    return FlightPlan(traj, tuple(timeline), t0, t_end, lands, vmax, amax, then, tuple(phases))


def plan_hold(t0: float, ref: np.ndarray, settings: FlightSettings = FlightSettings()) -> FlightPlan:
    """Stop smoothly from the reference ``ref`` (18,) at ``t0`` and hold there, never brought to the ground.

    As PX4's Hold (``Loiter::set_loiter_position``: the loiter item from the
    current position with braking) the horizontal stop is the braked one and
    the altitude is the one the vehicle is at, so a reference going down stops
    vertically in the time its own descent needs, not stretched over a long
    horizontal brake. A descent too low to stop above the ground touches down
    (the land detector then ends the hold, as PX4's). Departure (one line): a
    descent stopped under :data:`HOLD_FLOOR_M` above home climbs back to it (PX4
    would hover there, a hand's width over the ground; a hold here stays clear of it).
    """
    legs, t, pos, yaw = start_from(t0, ref, settings, floor_d=-HOLD_FLOOR_M)
    legs.append(PiecewisePolynomial.constant(t, pos, yaw))
    return finish(legs, (), t0, t, False)


def plan_takeoff(
    t0: float, pos_ned, yaw: float, altitude: float, settings: FlightSettings = FlightSettings()
) -> FlightPlan:
    """Climb vertically from rest at ``pos_ned`` to ``altitude`` m above home, then hold."""
    c = climb(t0, pos_ned, -altitude, settings.climb_speed, settings.acc_max, yaw)
    return finish([c], (), t0, c.duration, False)


def plan_land(t0: float, ref: np.ndarray, settings: FlightSettings = FlightSettings()) -> FlightPlan:
    """Stop smoothly from ``ref``, then descend at the land speed until touchdown."""
    legs, t, pos, yaw = start_from(t0, ref, settings)
    legs.append(descent(t, pos, settings.land_speed, settings.acc_max, yaw))
    return finish(legs, (), t0, t, True)


# --------------------------------------------------------------------------
# Headings
# --------------------------------------------------------------------------
MIN_BEARING_M = 0.5  # m: a horizontal move shorter than this keeps the heading


def bearing(frm, to) -> float | None:
    """Heading (rad, from north towards east) from ``frm`` to ``to`` (NED), or None when closer than 0.5 m."""
    dn, de = float(to[0] - frm[0]), float(to[1] - frm[1])
    return math.atan2(de, dn) if math.hypot(dn, de) >= MIN_BEARING_M else None


def heading_for(mode: float, frm, to, yaw_now: float, home=(0.0, 0.0, 0.0)) -> float:
    """The heading ``MPC_YAW_MODE`` asks for on a leg ``frm -> to`` (unwrapped the short way from ``yaw_now``).

    0 and 3: along the leg; 1: towards home; 2: away from home (both seen from ``to``);
    a leg too short to have a direction keeps ``yaw_now``.
    """
    m = int(mode)
    if m == YawMode.TOWARDS_HOME:
        b = bearing(to, home)
    elif m == YawMode.AWAY_FROM_HOME:
        b = bearing(home, to)
    else:
        b = bearing(frm, to)
    if b is None:
        return yaw_now
    return yaw_now + math.remainder(b - yaw_now, 2.0 * math.pi)


def _derivatives(ref: np.ndarray) -> np.ndarray:
    """Vel .. snap of north, east, down, yaw of a reference (4, 4): a MinSnap ``start``."""
    start = np.zeros((4, 4))
    start[:, :3] = np.asarray(ref[REF_DERIVATIVES], dtype=float).reshape(4, 3)
    start[0, 3] = ref[REF_YAW_DERIVATIVES][0]
    start[1, 3] = ref[REF_YAW_DERIVATIVES][1]
    return start


# --------------------------------------------------------------------------
# Go-to (DO_REPOSITION), return (RTL), orbit
# --------------------------------------------------------------------------
def _goal_yaw(yaw: float, y0: float, frm, to, settings: FlightSettings) -> float:
    """The heading at the end of a leg from heading ``y0``: ``yaw`` the short way, or ``MPC_YAW_MODE``'s when NaN."""
    if math.isfinite(yaw):
        return y0 + math.remainder(yaw - y0, 2.0 * math.pi)
    return heading_for(settings.yaw_mode, frm, to, y0)


def _line(t0: float, p0, p1, speed: float, y0: float, y1: float, settings: FlightSettings) -> PiecewisePolynomial:
    """A rest-to-rest straight leg at ``speed`` within PX4's acceleration, jerk and vertical speed limits."""
    return line(t0, p0, p1, speed, settings.acc_max, y0, y1, settings.yaw_rate_max, speed_up=settings.auto_up,
                speed_down=settings.auto_down, jerk_max=settings.jerk_max)


def plan_goto(t0: float, ref: np.ndarray, target_ned, yaw: float, speed: float,
              settings: FlightSettings = FlightSettings(), from_ground: bool = False) -> FlightPlan:
    """From the reference in force ``ref`` (moving or not) to ``target_ned`` and hold there, C^4 throughout.

    ``target_ned`` components that are NaN keep the reference's; ``yaw`` NaN
    takes ``MPC_YAW_MODE``'s heading for the leg; ``speed`` (m/s, horizontal)
    <= 0 or NaN is ``MPC_XY_CRUISE``, never above ``MPC_XY_VEL_MAX``.
    ``from_ground``: the vehicle rests on the ground; it climbs vertically to
    the target's altitude first (at ``MPC_TKO_SPEED``, as PX4 takes off on a
    reposition above it), then flies the leg.
    """
    ref = np.asarray(ref, dtype=float)
    if from_ground:
        p_ground = ref[REF_POS].copy()
        d_target = float(target_ned[2]) if math.isfinite(target_ned[2]) else p_ground[2]
        if d_target < p_ground[2] - SAME_POINT_M:
            c = climb(t0, p_ground, d_target, settings.climb_speed, settings.acc_max, float(ref[REF_YAW]))
            rest = plan_goto(c.duration, c.end_value(), target_ned, yaw, speed, settings)
            return finish([c, rest.trajectory], (), t0, rest.t_end, False)
    p0 = ref[REF_POS].copy()
    target = np.array([p0[i] if not math.isfinite(v) else float(v) for i, v in enumerate(target_ned)])
    v = speed if (math.isfinite(speed) and speed > 0) else settings.cruise_speed
    v = min(v, settings.max_speed)
    y0 = float(ref[REF_YAW])
    y1 = _goal_yaw(yaw, y0, p0, target, settings)
    if np.linalg.norm(target - p0) < SAME_POINT_M and abs(y1 - y0) < 1e-9:
        return plan_hold(t0, ref, settings)
    if is_moving(ref):
        direct = MinSnap([p0, target], v, acc_max=settings.acc_max, yaw=[y0, y1], t0=t0, start=_derivatives(ref),
                         yaw_rate_max=settings.yaw_rate_max)
        if within_envelope(direct, t0, direct.duration, ref, target, settings.acc_max):
            legs = [direct]
        else:  # carried by the moving start outside the box of start, stop and target: brake, then go
            legs, t, p0, y0 = start_from(t0, ref, settings)
            y1 = _goal_yaw(yaw, y0, p0, target, settings)
            if np.linalg.norm(target - p0) >= SAME_POINT_M or abs(y1 - y0) >= 1e-9:
                legs.append(_line(t, p0, target, v, y0, y1, settings))
    else:
        legs = [_line(t0, p0, target, v, y0, y1, settings)]
    leg = legs[-1]
    end = leg.end_value()
    legs.append(PiecewisePolynomial.constant(leg.duration, end[REF_POS], float(end[REF_YAW])))
    return finish(legs, (), t0, leg.duration, False)


ENVELOPE_MARGIN_M = 0.05  # m: what a leg may stray beyond the box of its start, its stop and its target


def within_envelope(traj, t0: float, t1: float, ref: np.ndarray, target, acc_max: float, n: int = 400) -> bool:
    """True when ``traj`` over ``[t0, t1]`` stays inside the box spanned by the start, the target and the point
    the start's velocity would stop at under ``acc_max`` (plus :data:`ENVELOPE_MARGIN_M`), on every axis.

    A leg re-planned from a moving reference (its velocity .. snap carried in)
    can otherwise swing far outside: a long leg that begins with a large snap
    dives tens of metres before it turns (a go-to taken a second into a takeoff).
    """
    ref = np.asarray(ref, dtype=float)
    p0, v0 = ref[REF_POS], ref[REF_VEL]
    stop = p0 + v0 * np.abs(v0) / (2.0 * acc_max)
    pts = np.stack([p0, stop, np.asarray(target, dtype=float)])
    lo, hi = pts.min(axis=0) - ENVELOPE_MARGIN_M, pts.max(axis=0) + ENVELOPE_MARGIN_M
    r = traj.sample_many(np.linspace(t0, t1, n))[:, 0:3]
    return bool(np.all(r >= lo) and np.all(r <= hi))


def plan_return(t0: float, ref: np.ndarray, target_ned, settings: FlightSettings = FlightSettings()) -> FlightPlan:
    """PX4's return (multicopter, ``RTL_TYPE`` 0) from the reference in force to ``target_ned`` (home or a rally point).

    Brake; climb to ``RTL_RETURN_ALT`` above home (stay higher if already
    higher); fly straight over the target at ``MPC_XY_CRUISE``; descend to
    ``RTL_DESCEND_ALT`` (if higher; vertical legs at ``MPC_Z_V_AUTO_UP`` / ``_DN``); wait ``RTL_LAND_DELAY``; land. With
    ``RTL_LAND_DELAY`` -1 the plan ends hovering at the descent altitude. A
    target within 1 m horizontally skips the climb and the transit.
    """
    legs, t, pos, yaw = start_from(t0, ref, settings)
    target = np.asarray(target_ned, dtype=float)
    far = math.hypot(target[0] - pos[0], target[1] - pos[1]) >= 1.0
    up, down = settings.auto_up, settings.auto_down
    phases = [("climb", t0)]

    def vertical(d_target: float, speed: float) -> None:
        nonlocal t, pos
        if abs(d_target - pos[2]) >= SAME_POINT_M:
            c = climb(t, pos, d_target, speed, settings.acc_max, yaw)
            legs.append(c)
            t = c.duration
            pos = c.end_value()[REF_POS].copy()

    if far:
        vertical(min(pos[2], target[2] - settings.rtl_return_alt), up)
        over = np.array([target[0], target[1], pos[2]])
        y1 = heading_for(settings.yaw_mode, pos, over, yaw)
        leg = _line(t, pos, over, min(settings.cruise_speed, settings.max_speed), yaw, y1, settings)
        phases.append(("return", t))
        legs.append(leg)
        t = leg.duration
        end = leg.end_value()
        pos, yaw = end[REF_POS].copy(), float(end[REF_YAW])
    phases.append(("descend", t))
    vertical(max(pos[2], target[2] - settings.rtl_descend_alt), down)
    if settings.rtl_land_delay < 0:
        legs.append(PiecewisePolynomial.constant(t, pos, yaw))
        return finish(legs, (), t0, math.inf, False, phases=phases)
    if settings.rtl_land_delay > 0:
        legs.append(PiecewisePolynomial.constant(t, pos, yaw))
        t += settings.rtl_land_delay
    phases.append(("land", t))
    legs.append(descent(t, pos, settings.land_speed, settings.acc_max, yaw))
    return finish(legs, (), t0, t, True, phases=phases)
