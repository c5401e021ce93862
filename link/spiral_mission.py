"""The paper's spiral (eq. 58) as a flyable mission: takeoff, spline waypoints, landing.

Eq. (58) is ``xi_d = [0.5 t, 5 sin(pi t/25), 5 cos(pi t/25) - 2]`` m in NED: a
helix about the north axis advancing 0.5 m/s, radius 5 m, one turn per 50 s,
whose *down* coordinate oscillates between -7 m and +3 m, i.e. it starts 3 m
below the origin. A mission keeps that shape and speed and only lifts it: the
down offset ``-2`` becomes ``-(altitude + radius)`` so the lowest point (at
t = 0 and after every whole turn) is ``altitude`` metres above home, by
default 3 m.

The mission is, about a home (lat, lon, alt AMSL):

0. ``MAV_CMD_NAV_TAKEOFF`` straight up to ``altitude`` above home (where the
   spiral starts);
1. ``MAV_CMD_DO_CHANGE_SPEED`` to the spiral's speed along its path,
   ``sqrt(advance^2 + (radius omega)^2)`` (constant for a helix);
2. ``MAV_CMD_NAV_SPLINE_WAYPOINT`` at the spiral's points every
   ``1/samples_per_turn`` turn (default 1/16), from the first sample after t = 0
   to the end of the last turn, in ``MAV_FRAME_GLOBAL_RELATIVE_ALT``;
3. ``MAV_CMD_NAV_LAND`` below the last point.

Points are converted from local NED about home to WGS-84 latitude/longitude
by the adapter's own conversion (:mod:`link.geodesy`, the exact local tangent
plane), so the vehicle puts each waypoint back where it was sampled. Latitude and longitude are rounded to 1e-7 deg, what
MISSION_ITEM_INT carries, so an upload loses nothing of the file.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import all as mavlink

from controller.trajectory.spiral import Spiral, SpiralShape
from link.mission.item import Item
from link.mission.files import DEFAULT_HOME, Home, Mission, MissionFileError, write_mission

__all__ = ["SpiralMissionSpec", "spiral_mission", "spiral_points_ned", "sample_times", "ned_to_geodetic",
           "geodetic_to_ned", "build_parser", "output_paths", "main", "MIN_ALTITUDE", "MAX_ITEMS"]

MIN_ALTITUDE = 3.0  # m above home: the lowest a spiral mission may go
MAX_ITEMS = 500  # the vehicle's mission capacity (controller.transport.wire.MAX_MISSION_ITEMS)


@dataclass(frozen=True)
class SpiralMissionSpec:
    """The spiral's shape and how densely it is sampled; defaults are eq. (58) for 100 s."""

    radius: float = 5.0  # m
    period: float = 50.0  # s per turn (2 pi / omega; the paper's omega = pi/25 rad/s)
    advance: float = 0.5  # m/s, along north
    turns: float = 2.0  # turns (2 x 50 s = the paper's 100 s)
    altitude: float = MIN_ALTITUDE  # m above home, lowest point of the spiral
    samples_per_turn: int = 16  # spline waypoints per turn

    def __post_init__(self) -> None:
        checks = [
            (self.radius > 0, f"radius {self.radius} m must be positive"),
            (self.period > 0, f"period {self.period} s must be positive"),
            (self.advance >= 0, f"advance {self.advance} m/s must not be negative"),
            (self.turns > 0, f"turns {self.turns} must be positive"),
            (self.altitude >= MIN_ALTITUDE, f"altitude {self.altitude} m: the spiral must stay at least "
                                            f"{MIN_ALTITUDE:g} m above home"),
            (self.samples_per_turn >= 4, f"samples per turn {self.samples_per_turn} must be at least 4"),
        ]
        if not all(map(math.isfinite, (self.radius, self.period, self.advance, self.turns, self.altitude))):
            raise MissionFileError("spiral parameters must be finite numbers")
        for ok, text in checks:
            if not ok:
                raise MissionFileError(text)
        if self.n_samples + 3 > MAX_ITEMS:
            raise MissionFileError(
                f"{self.n_samples} waypoints: more than the vehicle's {MAX_ITEMS} items; "
                "use fewer turns or samples per turn")

    @property
    def omega(self) -> float:
        """rad/s."""
        return 2.0 * math.pi / self.period

    @property
    def duration(self) -> float:
        """s, the spiral's length in time."""
        return self.turns * self.period

    @property
    def speed(self) -> float:
        """m/s along the path (constant on a helix)."""
        return math.hypot(self.advance, self.radius * self.omega)

    @property
    def n_samples(self) -> int:
        return max(1, round(self.turns * self.samples_per_turn))

    def shape(self) -> SpiralShape:
        """Eq. (58)'s shape, lifted: the down offset -2 m becomes -(altitude + radius)."""
        return SpiralShape(advance=self.advance, radius=self.radius, omega=self.omega,
                           offset_down=-(self.altitude + self.radius))


def sample_times(spec: SpiralMissionSpec) -> np.ndarray:
    """s, the times of the spline waypoints (t = 0 is the takeoff point, not repeated)."""
    n = spec.n_samples
    return np.array([spec.duration * k / n for k in range(1, n + 1)])


def spiral_points_ned(spec: SpiralMissionSpec) -> np.ndarray:
    """(n, 3) m, the spline waypoints in NED about home, sampled from eq. (58)'s trajectory."""
    traj = Spiral(spec.shape())
    return np.array([traj.sample(float(t))[0:3] for t in sample_times(spec)])


def ned_to_geodetic(home: Home, north: float, east: float, down: float) -> tuple[float, float, float]:
    """(lat deg, lon deg, alt m AMSL) of a point given in NED metres about ``home`` (:mod:`link.geodesy`)."""
    return home.to_geodetic(north, east, down)


def geodetic_to_ned(home: Home, lat: float, lon: float, alt: float) -> tuple[float, float, float]:
    """Inverse of :func:`ned_to_geodetic` (``alt`` m AMSL)."""
    return home.to_ned(lat, lon, alt)


def _global_rel(cmd: int, home: Home, ned, params=(0.0, 0.0, 0.0, 0.0)) -> Item:
    lat, lon, _ = ned_to_geodetic(home, float(ned[0]), float(ned[1]), float(ned[2]))
    return Item(cmd, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, tuple(float(p) for p in params),
                round(lat, 7), round(lon, 7), round(-float(ned[2]), 3) + 0.0)


def spiral_mission(spec: SpiralMissionSpec = SpiralMissionSpec(), home: Home = DEFAULT_HOME) -> Mission:
    """Takeoff, change speed, the spline waypoints of the lifted eq. (58), land."""
    points = spiral_points_ned(spec)
    speed = round(spec.speed, 6)
    items = [
        # NAV_TAKEOFF: param1 pitch, param4 yaw (0: north); climbs above home to the spiral's start.
        _global_rel(mavlink.MAV_CMD_NAV_TAKEOFF, home, (0.0, 0.0, -spec.altitude)),
        # DO_CHANGE_SPEED: param1 speed type 1 (ground speed), param2 m/s, param3 -1 (throttle unchanged).
        Item(mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_FRAME_MISSION, (1.0, speed, -1.0, 0.0)),
    ]
    # NAV_SPLINE_WAYPOINT: param1 hold 0 s.
    items += [_global_rel(mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT, home, p) for p in points]
    # NAV_LAND: param1 abort altitude 0 (unused), param2 land mode 0, below the last point.
    items.append(_global_rel(mavlink.MAV_CMD_NAV_LAND, home, (points[-1][0], points[-1][1], 0.0)))
    return Mission(home, tuple(items), cruise_speed=speed, hover_speed=speed)


# --------------------------------------------------------------------------
# Command line: vtol-sitl mission spiral
# --------------------------------------------------------------------------
def build_parser(prog: str = "vtol-sitl mission spiral") -> argparse.ArgumentParser:
    d = SpiralMissionSpec()
    p = argparse.ArgumentParser(
        prog=prog,
        description="Write the paper's spiral (eq. 58) as a mission: takeoff, "
                    "spline waypoints, landing; QGC WPL 110 and/or QGroundControl .plan.",
    )
    p.add_argument("--radius", type=float, default=d.radius, help="m (default %(default)s)")
    p.add_argument("--period", type=float, default=d.period,
                   help="s per turn (default %(default)s: the paper's pi/25 rad/s)")
    p.add_argument("--advance", type=float, default=d.advance, help="m/s along north (default %(default)s)")
    p.add_argument("--turns", type=float, default=d.turns, help="number of turns (default %(default)s)")
    p.add_argument("--altitude", type=float, default=d.altitude,
                   help="m above home of the spiral's lowest point, at least 3 (default %(default)s)")
    p.add_argument("--samples-per-turn", type=int, default=d.samples_per_turn,
                   help="spline waypoints per turn (default %(default)s)")
    h = DEFAULT_HOME
    p.add_argument("--home", default=f"{h.lat},{h.lon},{h.alt}", metavar="LAT,LON,ALT",
                   help="home: deg, deg, m above mean sea level (default %(default)s)")
    p.add_argument("--format", choices=("waypoints", "plan", "both"), default="both",
                   help="file format (default %(default)s)")
    p.add_argument("--output", default="spiral", metavar="PATH",
                   help="output path; the suffix .waypoints/.plan is added (default %(default)s)")
    return p


def output_paths(output: str, fmt: str) -> list[tuple[Path, str]]:
    """The files ``--output``/``--format`` name: a known suffix is dropped, then each format's added."""
    base = Path(output)
    if base.suffix in (".waypoints", ".plan"):
        if fmt != "both" and base.suffix != f".{fmt}":
            raise MissionFileError(f"--output {output} does not match --format {fmt}")
        base = base.with_suffix("")
    fmts = ("waypoints", "plan") if fmt == "both" else (fmt,)
    return [(base.with_name(base.name + f".{f}"), f) for f in fmts]


def main(argv: list[str] | None = None, prog: str = "vtol-sitl mission spiral") -> int:
    """``vtol-sitl mission spiral``; raises :class:`MissionFileError` for bad parameters."""
    args = build_parser(prog).parse_args(argv)
    spec = SpiralMissionSpec(args.radius, args.period, args.advance, args.turns, args.altitude,
                             args.samples_per_turn)
    home = Home.parse(args.home)
    mission = spiral_mission(spec, home)
    for path, fmt in output_paths(args.output, args.format):
        if path.parent and not path.parent.is_dir():
            raise MissionFileError(f"{path.parent}: no such directory")
        write_mission(mission, path, fmt)
        print(f"wrote {path}: {len(mission.items)} items, {spec.turns:g} turn{'' if spec.turns == 1 else 's'} of radius "
              f"{spec.radius:g} m in {spec.duration:g} s at {spec.speed:.3f} m/s, "
              f"{spec.altitude:g}-{spec.altitude + 2 * spec.radius:g} m above home")
    return 0


if __name__ == "__main__":
    sys.exit(main())
