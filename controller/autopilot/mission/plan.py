"""The flight plan (a reference) a validated mission becomes.

:func:`plan_mission` turns a mission validated by
:mod:`controller.autopilot.mission.validate` into a
:class:`~controller.autopilot.flightplan.FlightPlan`: one
:class:`~controller.trajectory.min_snap.PiecewisePolynomial` reference, C^4
from start to end, and the time each item is reached.

How items are flown (the choices this module makes):

- TAKEOFF: vertical climb (or descent) from where the vehicle is to the item's
  altitude ``-pos_ned[2]``; the item's north/east are ignored, as most autopilots do.
- WAYPOINT and SPLINE_WAYPOINT: both are passed through smoothly by one
  minimum-snap spline per run of consecutive waypoints (the spline starts and
  ends at rest). A WAYPOINT whose ``param`` (MAV_CMD_NAV_WAYPOINT param1, hold
  time, s) is > 0 is a stop: the spline ends there at rest and the vehicle holds
  that long. SPLINE_WAYPOINT ignores ``param``.
- LOITER_TIME: fly to the item's position and stop, hold ``param`` seconds.
  DELAY: stop where the vehicle is and hold ``param`` seconds.
- LOITER_UNLIM: fly there, stop and hold until the current item is moved on
  (SET_MISSION_CURRENT) or another mode is chosen: the plan does not end.
- LOITER_TURNS: fly to the circle's point nearest the previous target and
  stop, join the circle (``param2`` m, > 0 clockwise) at the cruise speed,
  ``param`` turns, then leave it at rest where the turns end; the circle is
  :func:`controller.trajectory.hermite.circle_states` pieces, C^4 throughout.
- CHANGE_SPEED: ``param`` m/s becomes the cruise speed of the segments after it;
  ``param < 0`` means no change (MAVLink's -1), 0 is invalid. Between two
  waypoints it makes the one before it a stop (a C^6 spline cannot switch
  cruise speed at a knot without ringing); before the first waypoint of a run
  (after a takeoff, as the shipped missions have it) it costs nothing.
  Every speed is capped at ``MPC_XY_VEL_MAX``.
- JUMP: the items from the one with seq ``param2`` on are flown again,
  ``param`` more times (unrolled before planning,
  :func:`~controller.autopilot.mission.validate.expand`).
- IGNORED (camera, gimbal, region of interest): flown past, reached with the item before it.
- LAND: fly to the item's north/east at the current altitude (skipped when already
  there), stop, then descend at the land speed until touchdown, which ends the
  mission; the item's down is ignored. Items after a LAND are refused.
- RETURN: stop, and the mission ends in RTL (:mod:`controller.autopilot.modes.rtl`).
- A mission started on the ground whose first flown item is not a TAKEOFF climbs
  vertically to the altitude of its first target first.

Heading: an item's yaw (param4) is flown, the short way round; an item
without one takes ``MPC_YAW_MODE``'s (PX4's default 0: facing along the path,
here the bearing from the previous target to the next one at a waypoint
passed through, so the heading turns smoothly through it, and the bearing of
the arriving leg at a stop; 1 towards home, 2 away from home); vertical legs
keep the heading.

An item is *reached* (MISSION_ITEM_REACHED) when the vehicle arrives: a waypoint
at its knot, LOITER_TIME on arrival (and *done*, the current item moving on,
after its hold), TAKEOFF at the top of its climb, CHANGE_SPEED, JUMP and the
ignored items together with the item before them, LOITER_TURNS when its turns
end, LAND at touchdown (``t_reached = inf`` in the plan), RETURN when the
vehicle turns for home.
"""

from __future__ import annotations

import math

import numpy as np

from controller.autopilot.flightplan import (
    SAME_POINT_M,
    FlightPlan,
    ItemTiming,
    bearing,
    finish,
    heading_for,
    start_from,
)
from controller.autopilot.mission.capability import MissionLimits
from controller.autopilot.mission.validate import NAV_KINDS, Mission, MissionError, check_path, expand, flown_targets
from controller.autopilot.settings import FlightSettings, YawMode
from controller.model.enums import ItemKind, Mode, Result
from controller.model.state import REF_POS, REF_YAW
from controller.trajectory.hermite import DERIVS, circle_states, hermite_pieces, join
from controller.trajectory.min_snap import NCOL, MinSnap, PiecewisePolynomial, climb, descent

__all__ = ["plan_mission"]

class _Group:
    """A run of waypoints flown by one spline from rest to rest."""

    def __init__(self, pos, yaw):
        self.points = [np.asarray(pos, dtype=float)]
        self.yaws = [yaw]
        self.speeds: list[float] = []
        self.entries: list[tuple[int, int, float]] = []  # (point index, item index, hold s)

    def add(self, p, yaw, speed) -> None:
        p = np.asarray(p, dtype=float)
        if np.linalg.norm(p - self.points[-1]) < SAME_POINT_M and abs(yaw - self.yaws[-1]) < 1e-9:
            return
        self.points.append(p)
        self.yaws.append(yaw)
        self.speeds.append(speed)


_FLOWN_TO = (ItemKind.WAYPOINT, ItemKind.SPLINE_WAYPOINT, ItemKind.LOITER_TIME, ItemKind.LOITER_UNLIM)
_PASSED = (ItemKind.CHANGE_SPEED, ItemKind.JUMP, ItemKind.IGNORED)


def _headings(items, order, start_pos, start_yaw: float, mode: float) -> dict[int, float]:
    """``MPC_YAW_MODE``'s heading at each position in ``order`` whose item gives no yaw (module docstring)."""
    flown = [items[i] for i in order]
    path = flown_targets(flown, start_pos)  # (position in `order`, target position)
    out: dict[int, float] = {}
    yaw = start_yaw
    prev = np.asarray(start_pos, dtype=float)
    for k, (j, pos) in enumerate(path):
        it = flown[j]
        if it.kind == ItemKind.TAKEOFF or it.has_yaw:
            yaw = float(it.yaw) if it.has_yaw else yaw
            prev = pos
            continue
        passes = (it.kind == ItemKind.SPLINE_WAYPOINT or (it.kind == ItemKind.WAYPOINT and it.param == 0.0))
        nxt = path[k + 1][1] if passes and k + 1 < len(path) and flown[path[k + 1][0]].kind != ItemKind.TAKEOFF else None
        if int(mode) in (YawMode.TOWARDS_WAYPOINT, YawMode.ALONG_TRAJECTORY):
            # passed through: the bearing from the previous target to the next; a stop: the leg that arrives
            b = bearing(prev, nxt) if nxt is not None else None
            b = b if b is not None else bearing(prev, pos)
            if b is not None:
                yaw = yaw + math.remainder(b - yaw, 2.0 * math.pi)
        else:
            yaw = heading_for(mode, prev, pos, yaw)
        out[j] = yaw
        prev = pos
    return out


def _circle(t: float, it, pos: np.ndarray, yaw: float, speed: float, settings: FlightSettings):
    """LOITER_TURNS from rest at ``pos`` on the circle: (legs: a join, the turns, a stop; when the turns end; when the stop ends; where)."""
    center = np.asarray(it.pos_ned, dtype=float)
    radius = float(it.param2)
    r = abs(radius)
    v = min(speed, math.sqrt(0.9 * settings.acc_max * r), settings.max_speed)
    rate = math.copysign(v / r, radius)
    theta0 = math.atan2(pos[1] - center[1], pos[0] - center[0])
    lead = math.copysign(min(math.pi / 2, v * v / (settings.acc_max * r)), rate)  # the angle the join takes
    n = max(2, int(math.ceil(16 * float(it.param))))
    theta = theta0 + lead + (2.0 * math.pi * float(it.param) * np.arange(n + 1) / n) * math.copysign(1.0, rate)
    states = circle_states(theta, center[0:2], center[2], r, rate, np.full(n + 1, yaw), 0.0)
    rest = np.zeros((DERIVS, NCOL))
    rest[0, :3], rest[0, 3] = pos, yaw
    entry, t1 = join(t, rest, states[0], v, settings.acc_max, settings.yaw_rate_max)
    times = t + t1 + np.abs(theta - theta[0]) / abs(rate)
    turns = hermite_pieces(times, states)
    end = np.zeros((DERIVS, NCOL))
    end[0] = states[-1][0]
    stop, t2 = join(float(times[-1]), states[-1], end, v, settings.acc_max, settings.yaw_rate_max)
    t_end = float(times[-1]) + t2
    return [entry, turns, stop], float(times[-1]), t_end, end[0, :3].copy()


def plan_mission(
    mission: Mission,
    start_index: int,
    t0: float,
    ref: np.ndarray,
    on_ground: bool,
    settings: FlightSettings = FlightSettings(),
    limits: MissionLimits = MissionLimits(),
) -> FlightPlan:
    """The reference that flies ``mission`` from item ``start_index``, starting at ``t0``.

    ``ref`` (18,) is the reference in force at ``t0`` (on the ground: the measured
    position, at rest); a moving one is first brought to rest smoothly. Raises
    :class:`MissionError` (DENIED when the first target is out of reach from here).
    """
    if not 0 <= start_index < len(mission.items):
        raise MissionError(Result.INVALID, f"no item {start_index} in a mission of {len(mission.items)}")
    order = expand(mission.items, start_index)
    flown = [mission.items[i] for i in order]
    check_path(flown, np.asarray(ref[REF_POS], dtype=float), limits)
    legs, t, pos, yaw = start_from(t0, ref, settings)
    speed = min(mission.cruise_speed if mission.cruise_speed > 0 else settings.cruise_speed, settings.max_speed)
    timeline: list[ItemTiming] = []
    headings = _headings(mission.items, order, pos, yaw, settings.yaw_mode)

    nav = [it for it in flown if it.kind in NAV_KINDS]
    if on_ground and nav and nav[0].kind not in (ItemKind.TAKEOFF, ItemKind.LAND):
        target_down = nav[0].pos_ned[2]
        c = climb(t, pos, target_down, settings.climb_speed, settings.acc_max, yaw)
        legs.append(c)
        t = c.duration
        pos = c.end_value()[REF_POS].copy()

    group = _Group(pos, yaw)

    def flush() -> None:
        nonlocal t, pos, yaw, group
        if len(group.points) >= 2:
            m = MinSnap(
                np.array(group.points), np.array(group.speeds), acc_max=settings.acc_max,
                yaw=group.yaws, t0=t, yaw_rate_max=settings.yaw_rate_max,
            )
            legs.append(m)
            knots = m.knot_times
            end = m.end_value()
            pos, yaw = end[REF_POS].copy(), float(end[REF_YAW])
        else:
            knots = [t]
        for pi, idx, hold in group.entries:
            tr = float(knots[pi])
            timeline.append(ItemTiming(idx, mission.items[idx].seq, tr, tr + hold))
        t = float(knots[-1])
        group = _Group(pos, yaw)

    def attach(idx: int, hold: float = 0.0) -> None:
        group.entries.append((len(group.points) - 1, idx, hold))

    def hold_here(seconds: float) -> None:
        nonlocal t
        legs.append(PiecewisePolynomial.constant(t, pos, yaw))
        t += seconds

    lands, t_end, then = False, None, None
    for k, idx in enumerate(order):
        it = mission.items[idx]
        kind = ItemKind(it.kind)
        if kind == ItemKind.CHANGE_SPEED:
            if it.param > 0:
                new = min(float(it.param), settings.max_speed)
                if len(group.points) >= 2 and abs(new - speed) > 1e-9:
                    flush()  # a C^6 spline cannot change cruise speed at a knot: stop here
                speed = new
            attach(idx)
        elif kind in _PASSED:
            attach(idx)
        elif kind in _FLOWN_TO:
            y = headings.get(k, group.yaws[-1])
            if it.has_yaw:  # the short way round from the previous heading
                y = group.yaws[-1] + math.remainder(float(it.yaw) - group.yaws[-1], 2 * math.pi)
            group.add(it.pos_ned, y, speed)
            hold = float(it.param) if kind in (ItemKind.WAYPOINT, ItemKind.LOITER_TIME) else 0.0
            attach(idx, hold)
            if kind in (ItemKind.LOITER_TIME, ItemKind.LOITER_UNLIM) or hold > 0:
                flush()
                if kind == ItemKind.LOITER_UNLIM:
                    t_end = math.inf
                    break
                if hold > 0:
                    hold_here(hold)
        elif kind == ItemKind.DELAY:
            flush()
            timeline.append(ItemTiming(idx, it.seq, t, t + float(it.param)))
            hold_here(float(it.param))
        elif kind == ItemKind.LOITER_TURNS:
            center = np.asarray(it.pos_ned, dtype=float)
            b = bearing(center, group.points[-1])
            b = b if b is not None else yaw
            entry = center + abs(it.param2) * np.array([math.cos(b), math.sin(b), 0.0])
            group.add(entry, group.yaws[-1], speed)
            flush()
            circle, t_turns, t_stop, end = _circle(t, it, pos, yaw, speed, settings)
            legs.extend(circle)
            timeline.append(ItemTiming(idx, it.seq, t_turns, t_turns))
            t, pos = t_stop, end
            group = _Group(pos, yaw)
        elif kind == ItemKind.TAKEOFF:
            flush()
            if abs(it.pos_ned[2] - pos[2]) >= SAME_POINT_M:
                c = climb(t, pos, it.pos_ned[2], settings.climb_speed, settings.acc_max, yaw)
                legs.append(c)
                t = c.duration
                pos = c.end_value()[REF_POS].copy()
                group = _Group(pos, yaw)
            timeline.append(ItemTiming(idx, it.seq, t, t))
        elif kind == ItemKind.LAND:
            target = (it.pos_ned[0], it.pos_ned[1], group.points[-1][2])
            y = headings.get(k, group.yaws[-1])
            group.add(target, y if bearing(group.points[-1], target) is not None else group.yaws[-1], speed)
            flush()
            legs.append(descent(t, pos, settings.land_speed, settings.acc_max, yaw))
            timeline.append(ItemTiming(idx, it.seq, math.inf, math.inf))
            lands = True
            break
        elif kind == ItemKind.RETURN:
            flush()
            timeline.append(ItemTiming(idx, it.seq, t, t))
            then = Mode.RTL
            break
    if not lands:
        flush()
        legs.append(PiecewisePolynomial.constant(t, pos, yaw))
    return finish(legs, timeline, t0, t if t_end is None else t_end, lands, then)
