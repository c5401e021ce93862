"""Mission items for the planner's tests: the shape of the shipped spiral missions, waypoints, requests.

Not a test module.
"""

from __future__ import annotations

import math

from controller.model.enums import ItemKind as K
from controller.transport.wire import MissionItem, MissionRequest

HOME = (0.0, 0.0, 0.0)


def spiral_items(radius=3.0, period=20.0, advance=0.5, turns=1, alt=3.0, first_seq=1):
    """TAKEOFF, CHANGE_SPEED, the spiral every 1/16 turn, LAND: the shape of missions/*.waypoints."""
    w = 2 * math.pi / period
    seq = first_seq
    items = [MissionItem(K.TAKEOFF, seq, (0.0, 0.0, -alt))]
    items.append(MissionItem(K.CHANGE_SPEED, seq + 1, param=math.hypot(advance, radius * w)))
    seq += 2
    for k in range(1, int(16 * turns) + 1):
        t = k * period / 16
        pos = (advance * t, radius * math.sin(w * t), -(alt + radius - radius * math.cos(w * t)))
        items.append(MissionItem(K.SPLINE_WAYPOINT, seq, pos))
        seq += 1
    last = items[-1].pos_ned
    items.append(MissionItem(K.LAND, seq, (last[0], last[1], 0.0)))
    return items


def req(items, **kw) -> MissionRequest:
    return MissionRequest(kw.pop("mission_id", 1), tuple(items), **kw)


def wp(seq, n, e, alt, kind=K.WAYPOINT, param=0.0):
    return MissionItem(kind, seq, (n, e, -alt), param)
