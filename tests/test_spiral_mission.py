"""link.spiral_mission: eq. (58) as a mission, its parameters, the geodetic conversion, the command."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from controller.trajectory.spiral import Spiral, SpiralShape
from link.mission.files import DEFAULT_HOME, Home, MissionFileError, check_flyable, read_mission
from link.spiral_mission import (
    SpiralMissionSpec,
    geodetic_to_ned,
    main,
    ned_to_geodetic,
    output_paths,
    sample_times,
    spiral_mission,
    spiral_points_ned,
)

M = mavutil.mavlink


def test_defaults_are_the_papers_spiral():
    s = SpiralMissionSpec()
    assert (s.radius, s.advance, s.turns) == (5.0, 0.5, 2.0)
    assert s.omega == pytest.approx(math.pi / 25)
    assert s.duration == pytest.approx(100.0)
    assert s.speed == pytest.approx(math.hypot(0.5, 5 * math.pi / 25))


def test_points_are_eq58_shifted_down_by_altitude_plus_radius_minus_two():
    s = SpiralMissionSpec()
    pts = spiral_points_ned(s)
    paper = Spiral(SpiralShape())  # eq. (58) as printed: offset -2 m
    for t, p in zip(sample_times(s), pts):
        q = paper.sample(float(t))[0:3]
        assert p[0] == pytest.approx(q[0]) and p[1] == pytest.approx(q[1])
        assert p[2] - q[2] == pytest.approx(-(3.0 + 5.0) + 2.0)  # lifted by 6 m: lowest point 3 m up
    assert -pts[:, 2].min() == pytest.approx(13.0) and -pts[:, 2].max() == pytest.approx(3.0)


def test_sampling_every_sixteenth_turn():
    s = SpiralMissionSpec(turns=1.5, samples_per_turn=16)
    t = sample_times(s)
    assert len(t) == 24 and t[0] == pytest.approx(75 / 24) and t[-1] == pytest.approx(75.0)
    assert len(spiral_mission(s).items) == 24 + 3


def test_mission_structure_and_flyable():
    m = spiral_mission(SpiralMissionSpec(radius=3, period=20, turns=1), Home(10.0, 20.0, 100.0))
    check_flyable(m)
    cmds = [i.command for i in m.items]
    assert cmds[0] == M.MAV_CMD_NAV_TAKEOFF and cmds[1] == M.MAV_CMD_DO_CHANGE_SPEED
    assert cmds[-1] == M.MAV_CMD_NAV_LAND and set(cmds[2:-1]) == {M.MAV_CMD_NAV_SPLINE_WAYPOINT}
    assert m.items[1].params == (1.0, round(math.hypot(0.5, 3 * 2 * math.pi / 20), 6), -1.0, 0.0)
    assert m.home == Home(10.0, 20.0, 100.0)
    for i in m.items:
        if i.command != M.MAV_CMD_DO_CHANGE_SPEED:
            assert i.frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT
            assert round(i.lat, 7) == i.lat and round(i.lon, 7) == i.lon
    # the last waypoint is 10 m north (0.5 m/s x 20 s), directly above the landing
    n, e, _ = geodetic_to_ned(m.home, m.items[-2].lat, m.items[-2].lon, m.home.alt)
    assert n == pytest.approx(10.0, abs=0.01) and e == pytest.approx(0.0, abs=0.01)
    assert (m.items[-1].lat, m.items[-1].lon) == (m.items[-2].lat, m.items[-2].lon)


@pytest.mark.parametrize("lat", [0.0, 47.397742, -35.36, 70.0])
def test_geodetic_conversion_round_trip_and_scale(lat):
    home = Home(lat, 8.5, 488.0)
    la, lo, alt = ned_to_geodetic(home, 100.0, -50.0, -12.0)
    assert alt == pytest.approx(500.0, abs=2e-3)  # the ellipsoid drops ~1 mm over 112 m
    assert geodetic_to_ned(home, la, lo, alt) == pytest.approx((100.0, -50.0, -12.0), abs=1e-6)
    # a degree of latitude is 110.6-111.7 km on WGS-84
    assert 100.0 / (la - lat) == pytest.approx(111_100, rel=0.006)


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(radius=0), "radius"),
        (dict(period=-1), "period"),
        (dict(advance=-0.1), "advance"),
        (dict(turns=0), "turns"),
        (dict(altitude=2.9), "at least 3 m"),
        (dict(samples_per_turn=2), "samples per turn"),
        (dict(radius=math.nan), "finite"),
        (dict(turns=40), "more than the vehicle's 500 items"),
    ],
)
def test_bad_parameters(kw, match):
    with pytest.raises(MissionFileError, match=match):
        SpiralMissionSpec(**kw)


def test_output_paths():
    assert output_paths("a/b", "both") == [(Path("a/b.waypoints"), "waypoints"), (Path("a/b.plan"), "plan")]
    assert [str(p) for p, _ in output_paths("x.plan", "plan")] == ["x.plan"]
    assert [str(p) for p, _ in output_paths("x.plan", "both")] == ["x.waypoints", "x.plan"]
    with pytest.raises(MissionFileError, match="does not match"):
        output_paths("x.plan", "waypoints")


def test_main_writes_files(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["--radius", "10", "--turns", "1", "--home", "1,2,3", "--format", "plan",
                 "--output", str(out)]) == 0
    assert not (tmp_path / "s.waypoints").exists()
    m = read_mission(tmp_path / "s.plan")
    assert m.home == Home(1.0, 2.0, 3.0)
    alts = [i.alt for i in m.items if i.command == M.MAV_CMD_NAV_SPLINE_WAYPOINT]
    assert max(alts) == pytest.approx(23.0)
    assert "s.plan" in capsys.readouterr().out
    assert main(["--output", str(out)]) == 0
    assert read_mission(tmp_path / "s.waypoints").home == DEFAULT_HOME
    assert np.isclose(max(i.alt for i in read_mission(tmp_path / "s.waypoints").items), 13.0)
