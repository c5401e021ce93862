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
- CHANGE_SPEED: ``param`` m/s becomes the cruise speed of the segments after it;
  ``param < 0`` means no change (MAVLink's -1), 0 is invalid. Between two
  waypoints it makes the one before it a stop (a C^6 spline cannot switch
  cruise speed at a knot without ringing); before the first waypoint of a run
  (after a takeoff, as the shipped missions have it) it costs nothing.
- LAND: fly to the item's north/east at the current altitude (skipped when already
  there), stop, then descend at the land speed until touchdown, which ends the
  mission; the item's down is ignored. Items after a LAND are refused.
- A mission started on the ground whose first flown item is not a TAKEOFF climbs
  vertically to the altitude of its first target first.

An item is *reached* (MISSION_ITEM_REACHED) when the vehicle arrives: a waypoint
at its knot, LOITER_TIME on arrival (and *done*, the current item moving on,
after its hold), TAKEOFF at the top of its climb, CHANGE_SPEED together with
the item before it, LAND at touchdown (``t_reached = inf`` in the plan).
"""

from __future__ import annotations

import math

import numpy as np

from controller.autopilot.flightplan import SAME_POINT_M, FlightPlan, ItemTiming, finish, start_from
from controller.autopilot.mission.capability import MissionLimits
from controller.autopilot.mission.validate import NAV_KINDS, Mission, MissionError, check_path
from controller.autopilot.settings import FlightSettings
from controller.model.enums import ItemKind, Result
from controller.model.state import REF_POS, REF_YAW
from controller.trajectory.min_snap import MinSnap, PiecewisePolynomial, climb, descent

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
    items = mission.items[start_index:]
    if not 0 <= start_index < len(mission.items):
        raise MissionError(Result.INVALID, f"no item {start_index} in a mission of {len(mission.items)}")
    check_path(items, np.asarray(ref[REF_POS], dtype=float), limits)
    legs, t, pos, yaw = start_from(t0, ref, settings)
    speed = min(mission.cruise_speed if mission.cruise_speed > 0 else settings.cruise_speed, settings.max_speed)
    timeline: list[ItemTiming] = []

    nav = [it for it in items if it.kind in NAV_KINDS]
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
            timeline.append(ItemTiming(start_index + idx, mission.items[start_index + idx].seq, tr, tr + hold))
        t = float(knots[-1])
        group = _Group(pos, yaw)

    def attach(idx: int, hold: float = 0.0) -> None:
        group.entries.append((len(group.points) - 1, idx, hold))

    lands = False
    for idx, it in enumerate(items):
        kind = ItemKind(it.kind)
        if kind == ItemKind.CHANGE_SPEED:
            if it.param > 0:
                if len(group.points) >= 2 and abs(it.param - speed) > 1e-9:
                    flush()  # a C^6 spline cannot change cruise speed at a knot: stop here
                speed = min(float(it.param), settings.max_speed)
            attach(idx)
        elif kind in (ItemKind.WAYPOINT, ItemKind.SPLINE_WAYPOINT, ItemKind.LOITER_TIME):
            y = float(it.yaw) if it.has_yaw else group.yaws[-1]
            if it.has_yaw:  # the short way round from the previous heading
                y = group.yaws[-1] + math.remainder(y - group.yaws[-1], 2 * math.pi)
            group.add(it.pos_ned, y, speed)
            hold = float(it.param) if kind in (ItemKind.WAYPOINT, ItemKind.LOITER_TIME) else 0.0
            attach(idx, hold)
            if kind == ItemKind.LOITER_TIME or hold > 0:
                flush()
                if hold > 0:
                    legs.append(PiecewisePolynomial.constant(t, pos, yaw))
                    t += hold
        elif kind == ItemKind.TAKEOFF:
            flush()
            if abs(it.pos_ned[2] - pos[2]) >= SAME_POINT_M:
                c = climb(t, pos, it.pos_ned[2], settings.climb_speed, settings.acc_max, yaw)
                legs.append(c)
                t = c.duration
                pos = c.end_value()[REF_POS].copy()
                group = _Group(pos, yaw)
            timeline.append(ItemTiming(start_index + idx, it.seq, t, t))
        elif kind == ItemKind.LAND:
            group.add((it.pos_ned[0], it.pos_ned[1], group.points[-1][2]), group.yaws[-1], speed)
            flush()
            legs.append(descent(t, pos, settings.land_speed, settings.acc_max, yaw))
            timeline.append(ItemTiming(start_index + idx, it.seq, math.inf, math.inf))
            lands = True
            break
    if not lands:
        flush()
        legs.append(PiecewisePolynomial.constant(t, pos, yaw))
    return finish(legs, timeline, t0, t, lands)
