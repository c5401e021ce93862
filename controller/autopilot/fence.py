"""The geofence: inclusion and exclusion zones (polygons, circles), a return point, and PX4's distance limits.

PX4's rule (``Geofence::isInsidePolygonOrCircle``): the vehicle must be
inside at least one inclusion zone (when there is one) and inside no
exclusion zone; ``GF_MAX_HOR_DIST`` and ``GF_MAX_VER_DIST`` (0: off) bound
the horizontal distance from home and the height above it. Positions are
NED about home (m); a zone's vertices are north, east.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Zone", "Fence", "FenceError"]


class FenceError(ValueError):
    """A fence that cannot be accepted; ``index`` is the zone at fault (-1: the fence as a whole)."""

    def __init__(self, text: str, index: int = -1) -> None:
        super().__init__(text)
        self.text = text
        self.index = index


@dataclass(frozen=True)
class Zone:
    """A polygon (three or more vertices, ``radius`` 0) or a circle (one centre and its ``radius``, m)."""

    inclusion: bool
    vertices: tuple[tuple[float, float], ...]
    radius: float = 0.0

    @property
    def circle(self) -> bool:
        """A circle is one centre; a polygon three or more vertices."""
        return len(self.vertices) == 1

    def contains(self, n: float, e: float) -> bool:
        """As PX4's geofence reads a zone: inside a circle strictly within its radius (a radius of 0 or less holds
        no point), inside a polygon by ray casting (a polygon without area holds no point)."""
        if self.circle:
            cn, ce = self.vertices[0]
            return (n - cn) ** 2 + (e - ce) ** 2 < self.radius * abs(self.radius)
        inside = False
        v = self.vertices
        j = len(v) - 1
        for i in range(len(v)):  # ray casting along +east
            (ni, ei), (nj, ej) = v[i], v[j]
            if (ni > n) != (nj > n) and e < (ej - ei) * (n - ni) / (nj - ni) + ei:
                inside = not inside
            j = i
        return inside


@dataclass(frozen=True)
class Fence:
    """The zones and the return point (None: none); :meth:`build` checks them."""

    zones: tuple[Zone, ...] = ()
    return_ned: tuple[float, float, float] | None = None

    @classmethod
    def build(cls, zones, return_ned=None, max_range_m: float = 1000.0) -> "Fence":
        """A checked fence; raises :class:`FenceError` naming the first bad zone."""
        out = []
        for i, (inclusion, vertices, radius) in enumerate(zones):
            vertices = tuple((float(a), float(b)) for a, b in vertices)
            if not all(math.isfinite(c) for vtx in vertices for c in vtx) or not math.isfinite(radius):
                raise FenceError(f"zone {i + 1}: a vertex or the radius is not finite", i)
            if any(math.hypot(*vtx) > max_range_m for vtx in vertices):
                raise FenceError(f"zone {i + 1}: a vertex is more than {max_range_m:.0f} m from home", i)
            if len(vertices) == 2 or not vertices:
                raise FenceError(f"zone {i + 1}: a circle has one centre and a polygon 3 or more vertices, "
                                 f"not {len(vertices)}", i)
            if len(vertices) > 1 and radius != 0.0:
                raise FenceError(f"zone {i + 1}: a polygon has no radius", i)
            # stored as sent, as PX4's mission manager stores fence items: a circle of radius 0 or less and a
            # polygon without area are kept, and hold no point (Zone.contains)
            out.append(Zone(bool(inclusion), vertices, float(radius)))
        ret = None
        if return_ned is not None and all(math.isfinite(c) for c in return_ned):
            ret = tuple(float(c) for c in return_ned)
        return cls(tuple(out), ret)

    @property
    def empty(self) -> bool:
        return not self.zones

    def breach(self, pos_ned, max_hor: float = 0.0, max_ver: float = 0.0) -> str | None:
        """Why ``pos_ned`` is outside the fence (or the distance limits), or None when inside."""
        n, e, d = (float(c) for c in pos_ned[:3])
        if max_hor > 0.0 and math.hypot(n, e) > max_hor:
            return f"{math.hypot(n, e):.0f} m from home, GF_MAX_HOR_DIST {max_hor:g} m"
        if max_ver > 0.0 and -d > max_ver:
            return f"{-d:.0f} m above home, GF_MAX_VER_DIST {max_ver:g} m"
        had_inclusion = inside_inclusion = False
        for i, z in enumerate(self.zones):
            inside = z.contains(n, e)
            if z.inclusion:
                had_inclusion = True
                inside_inclusion |= inside
            elif inside:
                return f"inside exclusion zone {i + 1}"
        if had_inclusion and not inside_inclusion:
            return "outside the inclusion zones"
        return None

    def first_breach(self, points, max_hor: float = 0.0, max_ver: float = 0.0) -> tuple[int, str] | None:
        """The first of ``points`` (N, >= 3) outside, with why; None when all are inside."""
        for k, p in enumerate(np.asarray(points, dtype=float)):
            why = self.breach(p, max_hor, max_ver)
            if why is not None:
                return k, why
        return None
