"""The adapter under faults: the processes around it die and come back, and the fence, rally points and
mission it holds come back with them.

Real processes over real zenoh and UDP. Marked ``faults`` (and ``slow``). The
flood of bad frames (100,000 at the full stack) and the atheris target are in
tests/test_fuzz_mavlink.py; tests/test_link_adapter.py floods a lone adapter.
"""

from __future__ import annotations

import math
import time

import pytest
from link_harness import HOME, REPO, fields, ground_station, mavproxy_items, stack, wait_heartbeat, wait_ready
from pymavlink.dialects.v20 import common as M

from link import modes
from link.geodesy import Home
from link.mission.item import Item

pytestmark = [pytest.mark.faults, pytest.mark.slow]

MISSION = REPO / "missions" / "spiral-short.waypoints"
LOITER = modes.pack(modes.MAIN_AUTO, modes.SUB_LOITER)


def fly_until(gcs, seq, timeout=120.0):
    """MISSION_ITEM_REACHED seqs until ``seq`` is reached."""
    got = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = gcs.wait("MISSION_ITEM_REACHED", 2.0)
        if m is not None:
            got.append(m.seq)
            if m.seq >= seq:
                return got
    raise AssertionError(f"item {seq} not reached; got {got}")


FENCE, RALLY = M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY


def fence_and_rally():
    """A square inclusion fence of 120 m about home (the spiral flies inside it) and one rally point."""
    home = Home(*HOME)
    square = [Item(M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, M.MAV_FRAME_GLOBAL, (4, 0, 0, 0),
                   *home.to_geodetic(n, e, 0.0)[:2], 0.0, 0) for n, e in ((-60, -60), (-60, 60), (60, 60), (60, -60))]
    rally = [Item(M.MAV_CMD_NAV_RALLY_POINT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, (0, 0, 0, 0),
                  *home.to_geodetic(-15.0, 10.0, 0.0)[:2], 10.0, 0)]
    return square, rally


def start_mission(gcs):
    """Upload the fence, the rally point and the mission; arm; start."""
    square, rally = fence_and_rally()
    gcs.upload(square, mission_type=FENCE, check=True)
    gcs.upload(rally, mission_type=RALLY, check=True)
    items = mavproxy_items(MISSION)
    gcs.upload(items, check=True)
    gcs.arm(check=True)
    gcs.start_mission(check=True)
    return items


def same_fence_and_rally(gcs) -> bool:
    square, rally = fence_and_rally()
    return ([fields(m) for m in gcs.download(mission_type=FENCE)] == [fields(i.to_int(k, mission_type=FENCE))
                                                                      for k, i in enumerate(square)]
            and [fields(m) for m in gcs.download(mission_type=RALLY)] == [fields(rally[0].to_int(0, mission_type=RALLY))])


def test_controller_killed_mid_flight_is_reported_held_and_resumed(tmp_path):
    with stack(tmp_path, speed=1.0) as s:
        gcs = ground_station(s.gcs_port)
        try:
            wait_ready(gcs, s.procs["link"])
            items = start_mission(gcs)
            fly_until(gcs, 5)
            gcs.drain()
            t0 = time.monotonic()
            s.kill("controller")
            txt = gcs.wait("STATUSTEXT", 3.0, lambda m: m.text == "controller lost")
            t_text = time.monotonic() - t0
            hb = gcs.wait("HEARTBEAT", 3.0, lambda m: m.system_status == M.MAV_STATE_CRITICAL)
            t_hb = time.monotonic() - t0
            assert txt is not None and txt.severity == M.MAV_SEVERITY_CRITICAL and t_text < 1.0
            assert hb is not None and t_hb < 1.0
            # The simulator holds the vehicle where it was.
            time.sleep(0.5)
            gcs.drain()
            a = gcs.wait("LOCAL_POSITION_NED", 2.0)
            time.sleep(1.0)
            gcs.drain()
            b = gcs.wait("LOCAL_POSITION_NED", 2.0)
            assert a.z < -1.0 and math.dist((a.x, a.y, a.z), (b.x, b.y, b.z)) < 0.01
            # Restart: it comes up holding where the vehicle is and gets the fence, the rally point and the mission back.
            mark = gcs.seen.texts_heard
            s.start("controller")
            for what in ("fence", "rally points", "mission"):
                assert gcs.wait_text(f"{what} handed to the restarted", 30.0, since=mark) is not None, what
            assert gcs.wait_text("geofence: 1 zones", 5.0, since=mark) is not None  # the controller took it
            assert gcs.wait("HEARTBEAT", 10.0, lambda m: m.system_status == M.MAV_STATE_ACTIVE
                            and m.custom_mode == LOITER) is not None
            # Resume from item 6; the rest of the mission is flown and the vehicle lands.
            assert gcs.start_mission(6).result == M.MAV_RESULT_ACCEPTED
            rest = fly_until(gcs, len(items) - 1, 180)
            assert rest[-1] == len(items) - 1 and set(range(6, len(items))) <= set(rest)
            assert gcs.wait("EXTENDED_SYS_STATE", 30.0,
                            lambda m: m.landed_state == M.MAV_LANDED_STATE_ON_GROUND) is not None
        finally:
            gcs.close()


def test_adapter_killed_mid_flight_flight_goes_on_and_a_gcs_reconnects(tmp_path):
    with stack(tmp_path, speed=1.0) as s:
        gcs = ground_station(s.gcs_port)
        try:
            wait_ready(gcs, s.procs["link"])
            items = start_mission(gcs)
            fly_until(gcs, 3)
            gcs.drain()
            before = gcs.wait("LOCAL_POSITION_NED", 2.0)
            s.kill("link")
            time.sleep(2.0)
            assert s.procs["sim"].alive and s.procs["controller"].alive
            s.start("link")
            wait_heartbeat(gcs, s.procs["link"], 30.0)
            after = gcs.wait("LOCAL_POSITION_NED", 5.0)
            assert math.dist((before.x, before.y), (after.x, after.y)) > 0.5  # it flew on meanwhile
            hb = gcs.wait("HEARTBEAT", 3.0)
            assert hb.custom_mode == modes.pack(modes.MAIN_AUTO, modes.SUB_MISSION)  # still in AUTO.MISSION
            # The restarted adapter knows the mission again and reports the rest of the progress.
            reached = fly_until(gcs, len(items) - 1, 180)
            assert reached[-1] == len(items) - 1 and min(reached) > 3
            assert [fields(m) for m in gcs.download()] == [fields(m) for m in items]
            assert same_fence_and_rally(gcs)  # adopted from the store with the mission the controller flies
        finally:
            gcs.close()
