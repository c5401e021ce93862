"""The shipped missions (missions/): up to date, loadable by pymavlink and QGroundControl, the paper's shape; the fixtures."""

from __future__ import annotations

import json
import math
import re
import shlex
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil, mavwp

from link.mission.item import GLOBAL_FRAMES
from link.mission.files import check_flyable, read_mission
from link.spiral_mission import geodetic_to_ned
from sitl import cli

M = mavutil.mavlink
ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ROOT / "missions"
README = MISSIONS / "README.md"


def readme_commands() -> list[list[str]]:
    """The `vtol-sitl mission spiral ...` lines of missions/README.md, as argv lists."""
    lines = [ln.strip() for ln in README.read_text().splitlines()]
    cmds = [shlex.split(ln) for ln in lines if ln.startswith("vtol-sitl mission spiral ")]
    assert cmds, "missions/README.md lists no generating command"
    return cmds


def _output(argv: list[str]) -> str:
    return argv[argv.index("--output") + 1]


#: Hand-made fixtures, described in missions/README.md, not made by its commands.
FIXTURES = ("qgc-survey.plan",)
SHIPPED = sorted(p.name for p in MISSIONS.iterdir() if p.suffix in (".waypoints", ".plan") and p.name not in FIXTURES)
NAMES = sorted({Path(n).stem for n in SHIPPED})


def test_readme_commands_make_exactly_the_shipped_files(tmp_path):
    made = []
    for argv in readme_commands():
        out = _output(argv)
        assert out.startswith("missions/")
        local = str(tmp_path / Path(out).name)
        args = argv[1:]  # drop "vtol-sitl"
        args[args.index("--output") + 1] = local
        assert cli.main(args) == 0
        for suffix in (".waypoints", ".plan"):
            name = Path(out).name + suffix
            made.append(name)
            shipped = MISSIONS / name
            assert shipped.is_file(), f"{name} is generated but not shipped"
            assert (tmp_path / name).read_bytes() == shipped.read_bytes(), f"{name} is out of date"
    assert sorted(made) == SHIPPED  # and nothing shipped that the commands do not make


def test_three_missions_are_shipped():
    assert {"paper-spiral", "spiral-short", "spiral-wide"} <= set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_waypoints_load_with_mavwp(name):
    mission = read_mission(MISSIONS / f"{name}.waypoints")
    wp = mavwp.MAVWPLoader()
    n = wp.load(str(MISSIONS / f"{name}.waypoints"))
    assert n == len(mission.items) + 1  # line 0 is home
    home = wp.wp(0)
    assert home.frame == M.MAV_FRAME_GLOBAL and home.current == 1
    assert (home.x, home.y, home.z) == (mission.home.lat, mission.home.lon, mission.home.alt)
    cmds = [wp.wp(i).command for i in range(1, n)]
    assert cmds[0] == M.MAV_CMD_NAV_TAKEOFF
    assert cmds[1] == M.MAV_CMD_DO_CHANGE_SPEED
    assert set(cmds[2:-1]) == {M.MAV_CMD_NAV_SPLINE_WAYPOINT}
    assert cmds[-1] == M.MAV_CMD_NAV_LAND
    for i in range(1, n):
        w = wp.wp(i)
        item = mission.items[i - 1]
        assert w.seq == i and w.autocontinue == 1
        assert (w.frame, w.command) == (item.frame, item.command)
        assert (w.x, w.y, w.z) == (item.lat, item.lon, item.alt)
        if w.command != M.MAV_CMD_DO_CHANGE_SPEED:
            assert w.frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT


@pytest.mark.parametrize("name", NAMES)
def test_plan_has_what_qgroundcontrol_needs(name):
    plan = json.loads((MISSIONS / f"{name}.plan").read_text())
    assert plan["fileType"] == "Plan" and plan["version"] == 1
    assert isinstance(plan["groundStation"], str) and plan["groundStation"]
    assert plan["geoFence"]["version"] == 2 and plan["rallyPoints"]["version"] == 2
    m = plan["mission"]
    assert m["version"] == 2
    assert m["vehicleType"] == M.MAV_TYPE_QUADROTOR
    assert m["firmwareType"] in M.enums["MAV_AUTOPILOT"]
    assert m["cruiseSpeed"] > 0 and m["hoverSpeed"] > 0
    lat, lon, alt = m["plannedHomePosition"]
    assert -90 <= lat <= 90 and -180 <= lon <= 180 and math.isfinite(alt)
    assert m["items"]
    for n, it in enumerate(m["items"], start=1):
        assert it["type"] == "SimpleItem"
        assert it["doJumpId"] == n
        assert isinstance(it["autoContinue"], bool)
        assert it["command"] in M.enums["MAV_CMD"] and it["frame"] in M.enums["MAV_FRAME"]
        assert len(it["params"]) == 7
        if it["frame"] in GLOBAL_FRAMES:
            assert it["AltitudeMode"] == 1  # relative to home
            assert it["Altitude"] == it["params"][6]
            assert "AMSLAltAboveTerrain" in it
        else:
            assert "Altitude" not in it


@pytest.mark.parametrize("name", NAMES)
def test_plan_and_waypoints_hold_the_same_mission(name):
    a = read_mission(MISSIONS / f"{name}.waypoints")
    b = read_mission(MISSIONS / f"{name}.plan")
    assert a.home == b.home
    assert a.items == b.items
    speed = [i.params[1] for i in a.items if i.command == M.MAV_CMD_DO_CHANGE_SPEED]
    assert b.hover_speed == b.cruise_speed == speed[0]


def _spec_from_readme(name):
    for argv in readme_commands():
        if Path(_output(argv)).name == name:
            opt = {argv[i][2:]: argv[i + 1] for i in range(3, len(argv) - 1) if argv[i].startswith("--")}
            return {k: float(v) for k, v in opt.items() if k in ("radius", "period", "advance", "turns", "altitude")}
    raise AssertionError(name)


@pytest.mark.parametrize("name", NAMES)
def test_waypoints_lie_on_the_lifted_paper_spiral(name):
    """Every spline waypoint is on eq. (58) with the down offset -2 m replaced by -(altitude + radius)."""
    s = _spec_from_readme(name)
    r, period, v, turns, h0 = s["radius"], s["period"], s["advance"], s["turns"], s["altitude"]
    w = 2 * math.pi / period
    mission = read_mission(MISSIONS / f"{name}.waypoints")
    splines = [i for i in mission.items if i.command == M.MAV_CMD_NAV_SPLINE_WAYPOINT]
    assert len(splines) == round(16 * turns)  # every 1/16 turn
    ned = np.array([geodetic_to_ned(mission.home, i.lat, i.lon, mission.home.alt + i.alt) for i in splines])
    t = np.arange(1, len(splines) + 1) * (turns * period / len(splines))
    expect = np.column_stack([v * t, r * np.sin(w * t), r * np.cos(w * t) - (h0 + r)])
    assert np.max(np.abs(ned - expect)) < 0.01  # m: 1e-7 deg and 1 mm rounding
    alt = np.array([i.alt for i in splines])
    assert alt.min() >= 3.0 - 1e-9  # never below 3 m above home
    assert abs(alt.max() - (h0 + 2 * r)) < 0.01  # the top of each turn
    takeoff, change_speed, land = mission.items[0], mission.items[1], mission.items[-1]
    assert takeoff.alt == h0 and (takeoff.lat, takeoff.lon) == (mission.home.lat, mission.home.lon)
    assert change_speed.params[1] == pytest.approx(math.hypot(v, r * w), abs=1e-6)
    assert land.alt == 0.0 and (land.lat, land.lon) == (splines[-1].lat, splines[-1].lon)


def test_paper_spiral_is_the_papers_100_seconds():
    s = _spec_from_readme("paper-spiral")
    assert s == {"radius": 5.0, "period": 50.0, "advance": 0.5, "turns": 2.0, "altitude": 3.0}
    assert 2 * math.pi / s["period"] == pytest.approx(math.pi / 25)


def test_readme_states_the_home_the_files_state():
    home = read_mission(MISSIONS / "paper-spiral.plan").home
    text = README.read_text()
    assert re.search(rf"{home.lat}\b.*{home.lon}\b", text)


@pytest.mark.parametrize("name", FIXTURES)
def test_every_fixture_is_described_in_the_readme_and_flyable(name):
    assert (MISSIONS / name).is_file() and f"`{name}`" in README.read_text()
    mission = read_mission(MISSIONS / name)
    check_flyable(mission)
    assert mission.home == read_mission(MISSIONS / "paper-spiral.plan").home


def test_the_survey_fixture_is_a_qgroundcontrol_survey_with_camera_gimbal_fence_and_rally_points():
    plan = json.loads((MISSIONS / "qgc-survey.plan").read_text())
    survey = [it for it in plan["mission"]["items"] if it["type"] == "ComplexItem"]
    assert [it["complexItemType"] for it in survey] == ["survey"]
    inner = survey[0]["TransectStyleComplexItem"]["Items"]
    assert {it["command"] for it in inner} == {M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_DO_SET_CAM_TRIGG_DIST}
    commands = {it["command"] for it in plan["mission"]["items"] if it["type"] == "SimpleItem"}
    assert {M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, M.MAV_CMD_DO_MOUNT_CONTROL, M.MAV_CMD_SET_CAMERA_MODE} <= commands
    fence = plan["geoFence"]
    assert fence["version"] == 2 and fence["polygons"][0]["inclusion"] and not fence["circles"][0]["inclusion"]
    assert len(fence["breachReturn"]) == 3 and len(plan["rallyPoints"]["points"]) == 2
    m = read_mission(MISSIONS / "qgc-survey.plan")
    assert len(m.items) == 3 + len(inner) + 4 and len(m.fence) == 6 and len(m.rally) == 2
