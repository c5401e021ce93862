"""Unmodified MAVProxy, headless, flies the simulated vehicle through the MAVLink adapter.

MAVProxy reads commands from a stdin pipe (HOME is a scratch folder: it writes
``.mavproxy/`` there) and its output is matched line by line. It connects
with ``--master=udpin:127.0.0.1:PORT``, where the adapter sends. MAVProxy's
``mode MISSION`` cannot set a PX4 mode (pymavlink passes the mode tuple as a
float and fails), so the mission starts with ``long MISSION_START``, as a
MAVProxy user does with a PX4 vehicle.
"""

from __future__ import annotations

import pytest
from link_harness import REPO, MAVProxy, stack

pytestmark = pytest.mark.slow

MISSION = REPO / "missions" / "spiral-short.waypoints"


def test_mavproxy_loads_lists_arms_starts_and_reads_telemetry(tmp_path):
    home = tmp_path / "home"
    home.mkdir()
    with stack(tmp_path, speed=2.0) as s:
        mp = MAVProxy(s.gcs_port, tmp_path, home)
        try:
            mp.expect(r"Detected vehicle 1:1", 60)
            mp.expect(r"Received (\d+) parameters", 60)  # FTP refused at once, parameter protocol used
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
            mp.send("param show AP_TKO_ALT")
            mp.expect(r"AP_TKO_ALT\s+[0-9.]+", 30)
            mp.send("long DO_SET_MODE 1 4 3")  # PX4 AUTO.LOITER by hand: hold where it is
            mp.expect(r"DO_SET_MODE: ACCEPTED", 30)
            mp.expect(r"Mode LOITER", 30)
            mp.send("long DO_SET_MODE 1 4 4")  # AUTO.MISSION again, the README's stand-in for `mode MISSION`
            mp.expect(r"DO_SET_MODE: ACCEPTED", 30)
            mp.expect(r"Mode MISSION", 30)
            out = "\n".join(mp.lines)
            assert "fence breach" not in out.lower()
            assert "Traceback" not in s.log("link")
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
