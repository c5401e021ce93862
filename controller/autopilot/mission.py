"""Missions: validation of uploaded items, and the flight plan (a reference) they become.

A mission arrives as :class:`controller.transport.wire.MissionItem` tuples already in
local NED about home (the MAVLink adapter does the geodesy). :func:`validate`
checks it whole, before anything is replaced, and raises :class:`MissionError`
carrying the :class:`controller.model.enums.Result` to answer with. :func:`plan_mission`
turns a validated mission into a :class:`FlightPlan`: one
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
from dataclasses import dataclass

import numpy as np

from controller.params import gain
from controller.trajectory.min_snap import MinSnap, PiecewisePolynomial, brake, climb, descent
from controller.transport.wire import MAX_MISSION_ITEMS, MissionItem, MissionRequest
from controller.model.enums import ItemKind, Result

NAV_KINDS = frozenset(
    {ItemKind.TAKEOFF, ItemKind.WAYPOINT, ItemKind.SPLINE_WAYPOINT, ItemKind.LOITER_TIME, ItemKind.LAND}
)
SAME_POINT_M = 1e-3  # m: closer than this, two targets are one point


@dataclass(frozen=True)
class FlightSettings:
    """Vehicle settings the ground station sees as parameters (all REAL32 over MAVLink)."""

    takeoff_alt: float = gain(5.0, "AP_TKO_ALT", 0.5, 300.0, "m", "takeoff altitude when none is given")  # m
    cruise_speed: float = gain(2.0, "AP_CRUISE", 0.1, 15.0, "m/s", "mission speed until CHANGE_SPEED")  # m/s
    climb_speed: float = gain(1.0, "AP_CLIMB", 0.1, 5.0, "m/s", "peak vertical speed of a takeoff")  # m/s
    land_speed: float = gain(0.6, "AP_LAND_SPD", 0.2, 1.5, "m/s", "descent speed when landing")  # m/s
    acc_max: float = gain(2.5, "AP_ACC_MAX", 0.2, 6.0, "m/s^2", "peak planned acceleration")  # m/s^2
    yaw_rate_max: float = gain(0.8, "AP_YAW_RATE", 0.1, 3.0, "rad/s", "peak planned yaw rate")  # rad/s
    touchdown_s: float = gain(0.3, "AP_TD_CONFIRM", 0.02, 5.0, "s", "on the ground this long: touchdown")  # s
    disarm_delay: float = gain(2.0, "AP_DISARM_S", 0.0, 600.0, "s", "disarm after touchdown, 0 never")  # s


@dataclass(frozen=True)
class MissionLimits:
    """What an uploaded mission may ask for."""

    max_items: int = MAX_MISSION_ITEMS  # items
    max_range_m: float = 1000.0  # m, horizontal distance of any item from home
    max_altitude_m: float = 300.0  # m above home
    max_leg_m: float = 1000.0  # m, between consecutive targets; from the vehicle to the first: "unreachable"
    max_total_m: float = 20000.0  # m, the whole path
    max_hold_s: float = 3600.0  # s, LOITER_TIME and WAYPOINT hold
    max_speed: float = 15.0  # m/s, CHANGE_SPEED and the mission's cruise speed


class MissionError(ValueError):
    """A mission that cannot be accepted or flown; ``result`` is the answer to give."""

    def __init__(self, result: Result, text: str, index: int = -1) -> None:
        super().__init__(text)
        self.result = result
        self.index = index  # position in the items (-1: the mission as a whole)
        self.text = text


@dataclass(frozen=True)
class Mission:
    """A validated mission. ``cruise_speed`` 0 means the vehicle's AP_CRUISE at start."""

    mission_id: int
    items: tuple[MissionItem, ...]
    cruise_speed: float  # m/s

    def index_of(self, seq: int) -> int | None:
        """Position of the first item whose seq is >= ``seq`` (None: past the end)."""
        for i, it in enumerate(self.items):
            if it.seq >= seq:
                return i
        return None


def _finite(*vals) -> bool:
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals)


def _path(items, start_pos) -> list[tuple[int, np.ndarray]]:
    """The targets the vehicle flies through, with the item index of each, from ``start_pos``."""
    pos = np.asarray(start_pos, dtype=float)
    out = []
    for i, it in enumerate(items):
        p = np.asarray(it.pos_ned, dtype=float)
        if it.kind == ItemKind.TAKEOFF:
            pos = np.array([pos[0], pos[1], p[2]])
        elif it.kind in (ItemKind.WAYPOINT, ItemKind.SPLINE_WAYPOINT, ItemKind.LOITER_TIME):
            pos = p
        elif it.kind == ItemKind.LAND:
            pos = np.array([p[0], p[1], pos[2]])
        else:
            continue
        out.append((i, pos))
    return out


def validate(request: MissionRequest, current_pos_ned, limits: MissionLimits = MissionLimits()) -> Mission:
    """Check a mission whole; return it validated or raise :class:`MissionError`.

    Results: too many items -> NO_SPACE; an item kind this controller does not fly
    -> UNSUPPORTED; non-finite or out-of-range values, seqs decreasing (equal seqs
    are allowed: the adapter may split one MAVLink item into two), items
    after LAND, legs or a path too long -> INVALID; a first target farther than
    ``max_leg_m`` from ``current_pos_ned`` -> DENIED (unreachable from here).
    An empty mission is valid (it clears the mission).
    """
    items = tuple(request.items)
    if len(items) > limits.max_items:
        raise MissionError(Result.NO_SPACE, f"{len(items)} items, at most {limits.max_items}")
    if not _finite(request.cruise_speed) or not 0.0 <= request.cruise_speed <= limits.max_speed:
        text = f"cruise speed {request.cruise_speed} outside [0, {limits.max_speed}] m/s"
        raise MissionError(Result.INVALID, text)
    last_seq = -1
    landed = False
    for i, it in enumerate(items):
        where = f"item {i} (seq {getattr(it, 'seq', '?')})"
        try:
            kind = ItemKind(it.kind)
        except (ValueError, TypeError):
            raise MissionError(Result.UNSUPPORTED, f"{where}: unsupported kind {it.kind!r}", i) from None
        is_int = isinstance(it.seq, (int, np.integer)) and not isinstance(it.seq, bool)
        if not is_int or not 0 <= it.seq <= 65535 or it.seq < last_seq:
            raise MissionError(Result.INVALID, f"{where}: seq must not decrease (previous {last_seq})", i)
        last_seq = it.seq
        if landed:
            raise MissionError(Result.INVALID, f"{where}: items after LAND are never flown", i)
        pos = tuple(it.pos_ned)
        if len(pos) != 3 or not _finite(*pos, it.param) or (it.has_yaw and not _finite(it.yaw)):
            raise MissionError(Result.INVALID, f"{where}: non-finite value", i)
        n, e, d = (float(v) for v in pos)
        if kind in NAV_KINDS and math.hypot(n, e) > limits.max_range_m:
            far = math.hypot(n, e)
            raise MissionError(Result.INVALID, f"{where}: {far:.0f} m from home, at most {limits.max_range_m:.0f} m", i)
        if kind in (ItemKind.TAKEOFF, ItemKind.WAYPOINT, ItemKind.SPLINE_WAYPOINT, ItemKind.LOITER_TIME):
            if not d < 0.0:
                raise MissionError(Result.INVALID, f"{where}: altitude {-d:g} m must be above home", i)
            if -d > limits.max_altitude_m:
                raise MissionError(Result.INVALID, f"{where}: altitude {-d:g} m over {limits.max_altitude_m:g} m", i)
        if kind in (ItemKind.LOITER_TIME, ItemKind.WAYPOINT) and not 0.0 <= it.param <= limits.max_hold_s:
            text = f"{where}: hold time {it.param:g} s outside [0, {limits.max_hold_s:g}]"
            raise MissionError(Result.INVALID, text, i)
        if kind == ItemKind.CHANGE_SPEED and not (it.param < 0.0 or 0.0 < it.param <= limits.max_speed):
            text = f"{where}: speed {it.param:g} m/s outside (0, {limits.max_speed:g}]"
            raise MissionError(Result.INVALID, text, i)
        landed = kind == ItemKind.LAND
    if items and not any(ItemKind(it.kind) in NAV_KINDS for it in items):
        raise MissionError(Result.INVALID, "no navigation item")
    check_path(items, current_pos_ned, limits)
    return Mission(int(request.mission_id), items, float(request.cruise_speed))


def check_path(items, current_pos_ned, limits: MissionLimits = MissionLimits()) -> None:
    """Leg lengths along the mission from ``current_pos_ned``; raise :class:`MissionError`."""
    pos = np.asarray(current_pos_ned, dtype=float)
    total = 0.0
    for k, (i, p) in enumerate(_path(items, pos)):
        leg = float(np.linalg.norm(p - pos))
        if leg > limits.max_leg_m:
            where = f"item {i} (seq {items[i].seq})"
            if k == 0:
                text = f"{where}: unreachable, {leg:.0f} m from the vehicle, at most {limits.max_leg_m:.0f} m"
                raise MissionError(Result.DENIED, text, i)
            text = f"{where}: leg of {leg:.0f} m, at most {limits.max_leg_m:.0f} m"
            raise MissionError(Result.INVALID, text, i)
        total += leg
        pos = p
    if total > limits.max_total_m:
        raise MissionError(Result.INVALID, f"path of {total:.0f} m, at most {limits.max_total_m:.0f} m")


# --------------------------------------------------------------------------
# Flight plans
# --------------------------------------------------------------------------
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

    ``t_end``: when the motion ends (the reference holds still after it) or, when
    ``lands``, when the final descent begins (it ends at touchdown).
    """

    trajectory: PiecewisePolynomial
    timeline: tuple[ItemTiming, ...] = ()
    t_start: float = 0.0  # s
    t_end: float = 0.0  # s
    lands: bool = False
    peak_speed: float = 0.0  # m/s, sampled
    peak_acc: float = 0.0  # m/s^2, sampled


def is_moving(ref: np.ndarray, tol: float = 1e-9) -> bool:
    """True when any derivative of the reference (18,) is nonzero."""
    return bool(np.any(np.abs(ref[3:15]) > tol) or abs(ref[16]) > tol or abs(ref[17]) > tol)


def _peaks(traj: PiecewisePolynomial, t0: float, t1: float) -> tuple[float, float]:
    if not t1 > t0:
        return 0.0, 0.0
    r = traj.sample_many(np.linspace(t0, t1, max(200, int((t1 - t0) * 50))))
    return float(np.linalg.norm(r[:, 3:6], axis=1).max()), float(np.linalg.norm(r[:, 6:9], axis=1).max())


def _start(t0: float, ref: np.ndarray, s: FlightSettings) -> tuple[list, float, np.ndarray, float]:
    """Legs that bring the reference to rest (a brake when it moves), and the rest state."""
    ref = np.asarray(ref, dtype=float)
    if is_moving(ref):
        b = brake(t0, ref, s.acc_max, s.yaw_rate_max)
        end = b.end_value()
        return [b], b.duration, end[0:3].copy(), float(end[15])
    return [], t0, ref[0:3].copy(), float(ref[15])


def _finish(legs, timeline, t0, t_end, lands) -> FlightPlan:
    traj = PiecewisePolynomial.concat(legs)
    vmax, amax = _peaks(traj, t0, t_end + (5.0 if lands else 0.0))
    return FlightPlan(traj, tuple(timeline), t0, t_end, lands, vmax, amax)


def plan_hold(t0: float, ref: np.ndarray, settings: FlightSettings = FlightSettings()) -> FlightPlan:
    """Stop smoothly from the reference ``ref`` (18,) at ``t0`` and hold there."""
    legs, t, pos, yaw = _start(t0, ref, settings)
    legs.append(PiecewisePolynomial.constant(t, pos, yaw))
    return _finish(legs, (), t0, t, False)


def plan_takeoff(
    t0: float, pos_ned, yaw: float, altitude: float, settings: FlightSettings = FlightSettings()
) -> FlightPlan:
    """Climb vertically from rest at ``pos_ned`` to ``altitude`` m above home, then hold."""
    c = climb(t0, pos_ned, -altitude, settings.climb_speed, settings.acc_max, yaw)
    return _finish([c], (), t0, c.duration, False)


def plan_land(t0: float, ref: np.ndarray, settings: FlightSettings = FlightSettings()) -> FlightPlan:
    """Stop smoothly from ``ref``, then descend at the land speed until touchdown."""
    legs, t, pos, yaw = _start(t0, ref, settings)
    legs.append(descent(t, pos, settings.land_speed, settings.acc_max, yaw))
    return _finish(legs, (), t0, t, True)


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
    check_path(items, np.asarray(ref[0:3], dtype=float), limits)
    legs, t, pos, yaw = _start(t0, ref, settings)
    speed = mission.cruise_speed if mission.cruise_speed > 0 else settings.cruise_speed
    timeline: list[ItemTiming] = []

    nav = [it for it in items if it.kind in NAV_KINDS]
    if on_ground and nav and nav[0].kind not in (ItemKind.TAKEOFF, ItemKind.LAND):
        target_down = nav[0].pos_ned[2]
        c = climb(t, pos, target_down, settings.climb_speed, settings.acc_max, yaw)
        legs.append(c)
        t = c.duration
        pos = c.end_value()[0:3].copy()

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
            pos, yaw = end[0:3].copy(), float(end[15])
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
                speed = float(it.param)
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
                pos = c.end_value()[0:3].copy()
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
    return _finish(legs, timeline, t0, t, lands)
