"""Unmodified MAVProxy, headless, flies the simulated vehicle through the MAVLink adapter.

MAVProxy reads commands from a stdin pipe (HOME is a scratch folder: it writes
``.mavproxy/`` there) and its output is matched line by line. It connects
with ``--master=udpin:127.0.0.1:PORT``, where the adapter sends. MAVProxy's
``mode MISSION`` cannot set a PX4 mode (pymavlink passes the mode tuple as a
float and fails), so the mission starts with ``long MISSION_START``, as a
MAVProxy user does with a PX4 vehicle.
"""

from __future__ import annotations

import contextlib
import time

import pytest
from link_harness import REPO, MAVProxy, stack

pytestmark = pytest.mark.slow

MISSION = REPO / "missions" / "spiral-short.waypoints"


def test_mavproxy_loads_lists_arms_starts_and_reads_telemetry(tmp_path):
    with mavproxy_on_a_stack(tmp_path, 2.0) as (s, mp):  # (FTP refused at once: the parameter protocol)
        mp.send(f"wp load {MISSION}")
        mp.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED", 30)
        mp.send("wp list")
        n = int(mp.expect(r"Saved (\d+) waypoints to way.txt", 30).group(1))
        assert n == 20
        listed = (tmp_path / "way.txt").read_text().splitlines()
        assert listed[0].startswith("QGC WPL 110") and len(listed) == 21
        assert _same_items(listed, MISSION)
        mp.send("arm throttle")
        mp.expect(r"COMPONENT_ARM_DISARM: ACCEPTED", 30)
        mp.expect(r"^ARMED", 30)
        mp.send("long MISSION_START 0 0")
        mp.expect(r"MISSION_START: ACCEPTED", 30)
        mp.expect(r"Mode MISSION", 30)
        mp.expect(r"reached item 3", 120)
        mp.send("status GLOBAL_POSITION_INT")
        m = mp.expect(r"GLOBAL_POSITION_INT \{.*lat : (\d+), lon : (\d+), .*relative_alt : (-?\d+)", 30)
        lat, lon, rel = (int(v) for v in m.groups())
        assert abs(lat - 473977420) < 2000 and abs(lon - 85455940) < 2000  # within ~20 m of home
        assert rel > 2000  # flying, above 2 m
        mp.send("param show MIS_TAKEOFF_ALT")
        mp.expect(r"MIS_TAKEOFF_ALT\s+[0-9.]+", 30)
        mp.send("long DO_SET_MODE 1 4 3")  # PX4 AUTO.LOITER by hand: hold where it is
        mp.expect(r"DO_SET_MODE: ACCEPTED", 30)
        mp.expect(r"Mode LOITER", 30)
        mp.send("long DO_SET_MODE 1 4 4")  # AUTO.MISSION again, the README's stand-in for `mode MISSION`
        mp.expect(r"DO_SET_MODE: ACCEPTED", 30)
        mp.expect(r"Mode MISSION", 30)
        out = "\n".join(mp.lines)
        assert "fence breach" not in out.lower()
        assert "Traceback" not in s.log("link")


@contextlib.contextmanager
def mavproxy_on_a_stack(tmp_path, speed: float):
    """A stack and a headless MAVProxy on it that has found the vehicle and read its parameters."""
    home_dir = tmp_path / "home"
    home_dir.mkdir()
    with stack(tmp_path, speed=speed) as s:
        mp = MAVProxy(s.gcs_port, tmp_path, home_dir)
        try:
            mp.expect(r"Detected vehicle 1:1", 60)
            mp.expect(r"Received (\d+) parameters", 60)
            yield s, mp
        finally:
            mp.close()


def _same_items(listed: list[str], mission) -> bool:
    """Compare item lines numerically (MAVProxy reformats the numbers)."""
    a = [[float(x) for x in ln.split("\t")] for ln in listed[1:]]
    b = [[float(x) for x in ln.split("\t")] for ln in mission.read_text().splitlines()[1:]]
    if len(a) != len(b):
        return False
    for ra, rb in zip(a, b):
        ra[1] = rb[1]  # the "current" flag is MAVProxy's to set
        if any(abs(x - y) > 1e-5 * max(1.0, abs(y)) for x, y in zip(ra, rb)):
            return False
    return True


def _wpl(rows) -> str:
    """QGC WPL 110 lines, every row an item (MAVProxy's rally and fence files hold no home line)."""
    lines = ["QGC WPL 110"]
    for k, (frame, cmd, p1, lat, lon, alt) in enumerate(rows):
        lines.append("\t".join(str(v) for v in (k, 0, frame, cmd, p1, 0, 0, 0, f"{lat:.8f}", f"{lon:.8f}", alt, 0)))
    return "\n".join(lines) + "\n"


def test_mavproxy_rally_and_fence_modules_upload_and_list_through_the_mission_protocol(tmp_path):
    """MAVProxy's rally and fence modules (mission types RALLY and FENCE): load, ACCEPTED, list back the same."""
    from pymavlink.dialects.v20 import common as M

    from controller.model.home import DEFAULT_HOME
    from link.geodesy import Home

    home = Home(*DEFAULT_HOME)  # the stack's default home
    at = lambda n, e: home.to_geodetic(n, e, 0.0)[:2]  # noqa: E731
    rally = [(M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_CMD_NAV_RALLY_POINT, 0, *at(30, -20), 15),
             (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_CMD_NAV_RALLY_POINT, 0, *at(-25, 10), 20)]
    fence = [(M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 4, *at(n, e), 0)
             for n, e in ((-80, -80), (-80, 80), (80, 80), (80, -80))]
    fence += [(M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 10, *at(40, 40), 0)]
    (tmp_path / "rally.wpl").write_text(_wpl(rally))
    (tmp_path / "fence.wpl").write_text(_wpl(fence))
    with mavproxy_on_a_stack(tmp_path, 1.0) as (s, mp):
        mp.send(f"rally load {tmp_path / 'rally.wpl'}")
        mp.expect(r"Got MISSION_ACK: TYPE_RALLY: ACCEPTED", 30)
        mp.send("rally list")
        assert int(mp.expect(r"Saved (\d+) rally items to (\S+)", 30).group(1)) == 2
        mp.send(f"fence load {tmp_path / 'fence.wpl'}")
        mp.expect(r"Got MISSION_ACK: TYPE_FENCE: ACCEPTED", 30)
        mp.send("fence list")
        saved = mp.expect(r"Saved (\d+) fence items to (\S+)", 30)
        assert int(saved.group(1)) == 5
        listed = [ln.split("\t") for ln in (tmp_path / saved.group(2)).read_text().splitlines()[1:]]  # its cwd
        assert [(int(r[2]), int(r[3]), float(r[4])) for r in listed] == [(f[0], f[1], f[2]) for f in fence]
        assert all(abs(float(r[8]) - f[3]) < 1e-6 and abs(float(r[9]) - f[4]) < 1e-6 for r, f in zip(listed, fence))
        mp.send("rally clear")
        mp.expect(r"Got MISSION_ACK: TYPE_RALLY: ACCEPTED", 30)
        out = "\n".join(mp.lines)
        assert "fence breach" not in out.lower() and "Traceback" not in s.log("link")
        assert "2 rally points" in s.log("link") and "geofence: 2 zones" in s.log("link")


def _position(mp) -> tuple[float, float, float]:
    """(lat, lon, m above home) from MAVProxy's ``status GLOBAL_POSITION_INT``."""
    mp.send("status GLOBAL_POSITION_INT")
    m = mp.expect(r"GLOBAL_POSITION_INT \{.*lat : (-?\d+), lon : (-?\d+), .*relative_alt : (-?\d+)", 30)
    lat, lon, rel = (int(v) for v in m.groups())
    return lat / 1e7, lon / 1e7, rel / 1000.0


def _wait_position(mp, pred, timeout: float):
    deadline = time.monotonic() + timeout
    while True:
        p = _position(mp)
        if pred(p):
            return p
        assert time.monotonic() < deadline, f"MAVProxy's position never met the condition: {p}"
        time.sleep(1.0)


def test_mavproxy_takeoff_mode_guided_to_a_point_and_rtl_to_home(tmp_path):
    """A takeoff, ``guided LAT LON ALT`` (ALT AMSL, as PX4 reads it) and a return, as MAVProxy flies PX4.

    MAVProxy 1.8's mode names (``rtl``, ``mode RTL``, ``mode TAKEOFF``) fail
    in MAVProxy itself for any PX4 vehicle (pymavlink's PX4 mode table holds
    tuples, packed where a float goes: "required argument is not a float"),
    so a MAVProxy user of PX4 returns with ``long NAV_RETURN_TO_LAUNCH`` or
    ``long DO_SET_MODE 29 4 5``; both are flown here.
    """
    from controller.model.home import DEFAULT_HOME
    from link.geodesy import Home

    home = Home(*DEFAULT_HOME)  # the stack's default home
    lat, lon, _ = home.to_geodetic(25.0, -10.0, 0.0)
    with mavproxy_on_a_stack(tmp_path, 1.0) as (s, mp):
        mp.send("param set RTL_RETURN_ALT 8")  # PX4's 60 m would make the return a long one
        time.sleep(1.0)
        mp.send("param show RTL_RETURN_ALT")
        mp.expect(r"RTL_RETURN_ALT\s+8", 30)
        mp.send("arm throttle")
        mp.expect(r"^ARMED", 30)
        mp.send("rtl")
        mp.expect(r"ERROR in command: required argument is not a float", 10)  # in MAVProxy: nothing is sent
        mp.send("long DO_SET_MODE 29 4 2")  # AUTO.TAKEOFF: up to MIS_TAKEOFF_ALT
        mp.expect(r"Mode TAKEOFF", 30)
        _wait_position(mp, lambda p: p[2] > 2.0, 60)
        mp.send(f"guided {lat:.7f} {lon:.7f} 5")  # a relative altitude: PX4 would fly to 5 m AMSL
        mp.expect(r"z is AMSL", 30)  # refused, saying why
        mp.send(f"guided {lat:.7f} {lon:.7f} {home.alt + 6.0:.1f}")  # DO_REPOSITION, COMMAND_INT
        p = _wait_position(mp, lambda p: abs(home.to_ned(p[0], p[1], home.alt)[0] - 25.0) < 1.0
                           and abs(home.to_ned(p[0], p[1], home.alt)[1] + 10.0) < 1.0, 60)
        assert abs(p[2] - 6.0) < 1.0
        mp.send("long DO_SET_MODE 29 4 5")  # AUTO.RTL
        mp.expect(r"Mode RTL", 30)
        mp.expect(r"^DISARMED", 150)  # landed at home, disarmed after COM_DISARM_LAND
        n, e, _ = home.to_ned(*_position(mp)[:2], home.alt)
        assert abs(n) < 1.0 and abs(e) < 1.0
        assert "Traceback" not in s.log("link")
