"""A mission checked whole, before anything is replaced, against the vehicle's capability.

A mission arrives as :class:`controller.transport.wire.MissionItem` tuples already in
local NED about home (the MAVLink adapter does the geodesy). :func:`validate`
checks it whole against :data:`~controller.autopilot.mission.capability.CAPABILITY`
and raises :class:`MissionError` carrying the :class:`controller.model.enums.Result`
to answer with; the held mission is then untouched.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.autopilot.mission.capability import CAPABILITY, Capability, MissionLimits
from controller.model.enums import ItemKind, Result
from controller.transport.wire import MissionItem, MissionRequest

__all__ = ["MissionError", "Mission", "validate", "check_path", "expand", "flown_targets", "NAV_KINDS", "ENDING_KINDS"]

NAV_KINDS = frozenset(
    {ItemKind.TAKEOFF, ItemKind.WAYPOINT, ItemKind.SPLINE_WAYPOINT, ItemKind.LOITER_TIME, ItemKind.LAND,
     ItemKind.LOITER_UNLIM, ItemKind.LOITER_TURNS}
)
#: Kinds that end the flight of a mission: nothing after them is ever flown.
ENDING_KINDS = frozenset({ItemKind.LAND, ItemKind.RETURN})
MAX_EXPANDED_ITEMS = 5000  # items once DO_JUMPs are unrolled


class MissionError(ValueError):
    """A mission that cannot be accepted or flown; ``result`` is the answer to give."""

    def __init__(self, result: Result, text: str, index: int = -1) -> None:
        super().__init__(text)
        self.result = result
        self.index = index  # position in the items (-1: the mission as a whole)
        self.text = text


@dataclass(frozen=True)
class Mission:
    """A validated mission. ``cruise_speed`` 0 means the vehicle's MPC_XY_CRUISE at start."""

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


def flown_targets(items, start_pos) -> list[tuple[int, np.ndarray]]:
    """The targets the vehicle flies through, with the item index of each, from ``start_pos``."""
    pos = np.asarray(start_pos, dtype=float)
    out = []
    for i, it in enumerate(items):
        p = np.asarray(it.pos_ned, dtype=float)
        if it.kind == ItemKind.TAKEOFF:
            pos = np.array([pos[0], pos[1], p[2]])
        elif it.kind in (ItemKind.WAYPOINT, ItemKind.SPLINE_WAYPOINT, ItemKind.LOITER_TIME, ItemKind.LOITER_UNLIM,
                         ItemKind.LOITER_TURNS):
            pos = p
        elif it.kind == ItemKind.LAND:
            pos = np.array([p[0], p[1], pos[2]])
        else:
            continue
        out.append((i, pos))
    return out


def validate(request: MissionRequest, current_pos_ned, capability: Capability = CAPABILITY) -> Mission:
    """Check a mission whole against ``capability``; return it validated or raise :class:`MissionError`.

    Results: too many items -> NO_SPACE; an item kind the vehicle does not fly
    -> UNSUPPORTED; non-finite or out-of-range values (the kind's parameter
    that travels as ``MissionItem.param``, the limits), seqs decreasing (equal
    seqs are allowed: the adapter may split one MAVLink item into two), items
    after LAND, legs or a path too long -> INVALID; a first target farther than
    ``max_leg_m`` from ``current_pos_ned`` -> DENIED (unreachable from here).
    An empty mission is valid (it clears the mission).
    """
    limits = capability.limits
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
        spec = capability.spec(getattr(it, "kind", None)) if isinstance(getattr(it, "kind", None), int) else None
        if spec is None:
            raise MissionError(Result.UNSUPPORTED, f"{where}: unsupported kind {getattr(it, 'kind', None)!r}", i)
        kind = spec.kind
        is_int = isinstance(it.seq, (int, np.integer)) and not isinstance(it.seq, bool)
        if not is_int or not 0 <= it.seq <= 65535 or it.seq < last_seq:
            raise MissionError(Result.INVALID, f"{where}: seq must not decrease (previous {last_seq})", i)
        last_seq = it.seq
        if landed:
            raise MissionError(Result.INVALID, f"{where}: items after {landed} are never flown", i)
        pos = tuple(it.pos_ned)
        if len(pos) != 3 or not _finite(*pos, it.param) or (it.has_yaw and not _finite(it.yaw)):
            raise MissionError(Result.INVALID, f"{where}: non-finite value", i)
        n, e, d = (float(v) for v in pos)
        if kind in NAV_KINDS and math.hypot(n, e) > limits.max_range_m:
            far = math.hypot(n, e)
            raise MissionError(Result.INVALID, f"{where}: {far:.0f} m from home, at most {limits.max_range_m:.0f} m", i)
        if kind in NAV_KINDS and spec.altitude_needed:
            if not d < 0.0:
                raise MissionError(Result.INVALID, f"{where}: altitude {-d:g} m must be above home", i)
            if -d > limits.max_altitude_m:
                raise MissionError(Result.INVALID, f"{where}: altitude {-d:g} m over {limits.max_altitude_m:g} m", i)
        rng = spec.params[spec.wire_param - 1] if spec.wire_param else None
        if rng is not None and not rng.accepts(it.param) and not (kind == ItemKind.CHANGE_SPEED and it.param < 0.0):
            raise MissionError(Result.INVALID, f"{where}: {it.param:g} is not a {rng.describe()}", i)
        radius = spec.params[2] if kind == ItemKind.LOITER_TURNS else None  # param3: the signed radius
        if radius is not None and not radius.accepts(it.param2):
            raise MissionError(Result.INVALID, f"{where}: {it.param2:g} is not a {radius.describe()}", i)
        if kind == ItemKind.JUMP:
            if not (float(it.param).is_integer() and 0 <= it.param <= 100):
                raise MissionError(Result.INVALID, f"{where}: jump repeat count {it.param:g} not in 0..100", i)
            if not any(j.seq == it.param2 for j in items):
                raise MissionError(Result.INVALID, f"{where}: jump to seq {it.param2:g}, not in the mission", i)
        landed = kind.name if kind in ENDING_KINDS else landed
    if items and not any(ItemKind(it.kind) in NAV_KINDS for it in items):
        raise MissionError(Result.INVALID, "no navigation item")
    expand(items, 0)  # DO_JUMPs that unroll to too many items are refused now, not at MISSION_START
    check_path(items, current_pos_ned, limits)
    return Mission(int(request.mission_id), items, float(request.cruise_speed))


def expand(items, start: int) -> list[int]:
    """The order items are flown in from ``start`` (indices), DO_JUMPs unrolled, each jump counting its repeats.

    A JUMP item stays in the list where it is passed (it is reached there);
    raises :class:`MissionError` (INVALID) past :data:`MAX_EXPANDED_ITEMS`.
    """
    left = {}
    order: list[int] = []
    i = start
    while 0 <= i < len(items):
        if len(order) >= MAX_EXPANDED_ITEMS:
            raise MissionError(Result.INVALID, f"jumps unroll the mission past {MAX_EXPANDED_ITEMS} items")
        it = items[i]
        order.append(i)
        if it.kind == ItemKind.JUMP:
            n = left.setdefault(i, int(it.param))
            if n > 0:
                left[i] = n - 1
                target = next((k for k, j in enumerate(items) if j.seq == it.param2), None)
                if target is not None:
                    i = target
                    continue
        if it.kind in ENDING_KINDS:
            break
        i += 1
    return order


def check_path(items, current_pos_ned, limits: MissionLimits = MissionLimits()) -> None:
    """Leg lengths along the mission from ``current_pos_ned``; raise :class:`MissionError`."""
    pos = np.asarray(current_pos_ned, dtype=float)
    total = 0.0
    for k, (i, p) in enumerate(flown_targets(items, pos)):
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
