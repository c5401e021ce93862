"""The MAVLink adapter end to end: real simulator, controller and adapter processes, a pymavlink GCS.

One flight per test module (the machine is shared; a flight costs tens of
seconds): upload a spiral mission, download and compare it, set a parameter
and see it take effect, arm, take off, fly the mission to its end with a
MISSION_ITEM_REACHED for every item, land. Then the controller's own
refusals (a mission it cannot fly) reach the ground as MAV_MISSION_RESULTs,
and a fence it holds refuses a mission outside it (bad fences leave it in force).
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import time

import numpy as np
import pytest
from link_harness import HOME, REPO, fields, ground_station, mavproxy_items, stack, wait_ready
from pymavlink.dialects.v20 import common as M

from link.geodesy import Home
from link.mission.item import Item

pytestmark = pytest.mark.slow

MISSION = REPO / "missions" / "spiral-short.waypoints"


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("e2e")
    shutil.copy(MISSION, tmp / MISSION.name)
    with stack(tmp, speed=0.0) as s:
        gcs = ground_station(s.gcs_port)
        try:
            wait_ready(gcs, s.procs["link"])
            s.gcs = gcs
            yield s
        finally:
            gcs.close()


def test_fly_a_spiral_mission_end_to_end(flight):
    gcs = flight.gcs
    items = mavproxy_items(MISSION)

    # Upload, download, compare.
    ack = gcs.upload(items)
    assert ack is not None and ack.type == M.MAV_MISSION_ACCEPTED
    assert [fields(m) for m in gcs.download()] == [fields(m) for m in items]

    # A parameter: the takeoff altitude (MIS_TAKEOFF_ALT) used when a takeoff gives none.
    v = gcs.param_set("MIS_TAKEOFF_ALT", 4.5)
    assert v is not None and v.param_value == pytest.approx(4.5)
    assert gcs.param_get("MIS_TAKEOFF_ALT").param_value == pytest.approx(4.5)

    # Arm (broadcast component, as MAVProxy sends it), take off with no altitude given. The flight runs free, as
    # fast as it can: PX4's preflight auto-disarm (10 s of simulated time armed on the ground) is put off.
    assert gcs.param_set("COM_DISARM_PRFLT", 120.0).param_value == pytest.approx(120.0)
    assert gcs.arm(target_component=0).result == M.MAV_RESULT_ACCEPTED
    assert gcs.wait("HEARTBEAT", 3.0, lambda m: m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED) is not None
    assert gcs.takeoff().result == M.MAV_RESULT_ACCEPTED
    # (AUTO.LOITER is also where it rests on the ground, as PX4: the end of the takeoff is its STATUSTEXT)
    assert gcs.wait("STATUSTEXT", 120.0, lambda m: "takeoff complete" in m.text) is not None
    alt = gcs.wait("GLOBAL_POSITION_INT", 2.0).relative_alt / 1000.0
    assert alt == pytest.approx(4.5, abs=0.3)  # the parameter took effect in the running controller

    # Mission start; every item reached; landing. Position and reference at 100 Hz (wall clock: the
    # simulation runs as fast as it can, so 10 Hz would leave seconds of flight between samples).
    for mid in (M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED):
        assert gcs.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, mid, 10000).result == M.MAV_RESULT_ACCEPTED
    assert gcs.start_mission().result == M.MAV_RESULT_ACCEPTED
    reached, errors, landed = [], [], False
    pos, ref = {}, {}
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and not landed:
        m = gcs.wait(["MISSION_ITEM_REACHED", "EXTENDED_SYS_STATE", "LOCAL_POSITION_NED",
                      "POSITION_TARGET_LOCAL_NED", "STATUSTEXT"], 5.0)
        if m is None:
            continue
        t = m.get_type()
        if t == "MISSION_ITEM_REACHED":
            reached.append(m.seq)
        elif t == "LOCAL_POSITION_NED":
            pos[m.time_boot_ms] = (m.x, m.y, m.z)
        elif t == "POSITION_TARGET_LOCAL_NED":
            ref[m.time_boot_ms] = (m.x, m.y, m.z)
        elif t == "STATUSTEXT" and m.severity <= M.MAV_SEVERITY_ERROR:
            errors.append(m.text)
        elif t == "EXTENDED_SYS_STATE" and reached and reached[-1] == len(items) - 1:
            landed = m.landed_state == M.MAV_LANDED_STATE_ON_GROUND
    assert not errors
    assert reached == list(range(1, len(items)))  # every item after home, in order, once
    assert landed
    mc = gcs.wait("MISSION_CURRENT", 3.0)
    assert mc.total == len(items) and mc.mission_state == M.MISSION_STATE_COMPLETE
    # Disarms by itself after touchdown (COM_DISARM_LAND).
    assert gcs.wait("HEARTBEAT", 10.0, lambda m: not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED) is not None

    # Tracking error from telemetry: each position against the reference interpolated at its (simulated)
    # time, where reference samples are close enough (< 0.5 s) for a linear interpolation to be fair.
    tr = np.array(sorted(ref), dtype=float)
    rv = np.array([ref[int(t)] for t in tr])
    tp = np.array([t for t in sorted(pos) if tr[0] <= t <= tr[-1]], dtype=float)
    k = np.searchsorted(tr, tp).clip(1, len(tr) - 1)
    ok = (tr[k] - tr[k - 1]) < 500
    tp = tp[ok]
    assert len(tp) > 50
    want = np.column_stack([np.interp(tp, tr, rv[:, i]) for i in range(3)])
    err = np.array([pos[int(t)] for t in tp]) - want
    rms = np.sqrt(np.mean(err ** 2, axis=0))
    print(f"RMS tracking error from telemetry (m): north {rms[0]:.3f} east {rms[1]:.3f} down {rms[2]:.3f}")
    assert np.all(rms < 0.5)


def test_controller_refusals_reach_the_ground(flight):
    gcs = flight.gcs
    before = [fields(m) for m in gcs.download()]
    far = mavproxy_items(MISSION)
    # Items 850 m north and 850 m south of home: each within the 1 km range the adapter checks (the
    # capability table's), but the leg between them (1.7 km) is more than the controller flies in one.
    home = Home(*HOME)
    for seq, north in ((5, 850.0), (6, -850.0)):
        lat, lon, _ = home.to_geodetic(north, 0.0, 0.0)
        far[seq] = dataclasses.replace(Item.from_message(far[seq]), lat=lat, lon=lon).to_int(seq)
    ack = gcs.upload(far)
    assert ack is not None and ack.type == M.MAV_MISSION_INVALID  # the controller's answer (the adapter's are PARAMn)
    assert gcs.wait("STATUSTEXT", 3.0, lambda m: "refused by the controller" in m.text) is not None
    assert [fields(m) for m in gcs.download()] == before
    # On the ground, disarmed: position mode is chosen (PX4's commander takes any mode while disarmed) and shown.
    assert gcs.set_mode(3, 0).result == M.MAV_RESULT_ACCEPTED
    assert gcs.wait("HEARTBEAT", 3.0, lambda h: h.custom_mode == 3 << 16) is not None
    assert gcs.set_mode(4, 3).result == M.MAV_RESULT_ACCEPTED
    # A takeoff below the vehicle (param7 is AMSL) is refused by the adapter, with the reason.
    ack = gcs.command_long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 10.0)
    assert ack.result == M.MAV_RESULT_DENIED


def _fence_items(half=40.0, count=4):
    home = Home(*HOME)
    corners = ((-half, -half), (-half, half), (half, half), (half, -half))[:max(count, 2)]
    return [Item(M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, M.MAV_FRAME_GLOBAL, (count, 0, 0, 0),
                 *home.to_geodetic(n, e, 0.0)[:2], 0.0, 0) for n, e in corners]


def _mission_to(north):
    home = Home(*HOME)
    lat, lon, _ = home.to_geodetic(north, 0.0, 0.0)
    return [Item(M.MAV_CMD_NAV_TAKEOFF, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, (0, 0, 0, float("nan")), 0, 0, 5.0),
            Item(M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, (0, 0, 0, float("nan")), lat, lon, 5.0),
            Item(M.MAV_CMD_NAV_LAND, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, (0, 0, 0, float("nan")), 0, 0, 0.0)]


def test_a_fence_the_controller_holds_refuses_missions_outside_it_and_bad_fences_leave_it(flight):
    gcs = flight.gcs
    fence_type, rally_type = M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY
    assert gcs.upload(_mission_to(20.0)).type == M.MAV_MISSION_ACCEPTED  # inside the fence to come
    held = [fields(m) for m in gcs.download()]
    mark = gcs.seen.texts_heard
    assert gcs.upload(_fence_items(), mission_type=fence_type).type == M.MAV_MISSION_ACCEPTED
    assert gcs.wait_text("geofence: 1 zones", 3.0, since=mark) is not None  # the controller's own word
    fence = [fields(m) for m in gcs.download(mission_type=fence_type)]
    assert fence == [fields(i.to_int(k, mission_type=fence_type)) for k, i in enumerate(_fence_items())]

    def outside_refused():
        mark = gcs.seen.texts_heard
        ack = gcs.upload(_mission_to(60.0))
        assert ack.type == M.MAV_MISSION_DENIED
        assert gcs.wait_text("outside the geofence", 3.0, since=mark) is not None
        assert [fields(m) for m in gcs.download()] == held

    outside_refused()
    nan_vertex = _fence_items()[0].to_float(0, mission_type=fence_type)
    nan_vertex.x = float("nan")
    for bad, result in (([nan_vertex] + _fence_items()[1:], M.MAV_MISSION_INVALID_PARAM5_X),
                        (_fence_items(count=2), M.MAV_MISSION_ERROR),  # 2 vertices
                        (_fence_items(count=4)[:3], M.MAV_MISSION_ERROR),  # says 4, gives 3
                        (_fence_items(count=3) + _fence_items(count=3)[:1], M.MAV_MISSION_ERROR)):  # 3, then a 4th
        mark = gcs.seen.texts_heard
        assert gcs.upload(bad, mission_type=fence_type).type == result
        assert gcs.wait_text("fence upload refused", 3.0, since=mark) is not None
        assert [fields(m) for m in gcs.download(mission_type=fence_type)] == fence
        outside_refused()  # the fence in force is still the controller's
    # Rally points go to the controller as they are; cleared, the fence lets the mission out.
    home = Home(*HOME)
    rally = [Item(M.MAV_CMD_NAV_RALLY_POINT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, (0, 0, 0, 0),
                  *home.to_geodetic(-20.0, 15.0, 0.0)[:2], 12.0, 0)]
    mark = gcs.seen.texts_heard
    assert gcs.upload(rally, mission_type=rally_type).type == M.MAV_MISSION_ACCEPTED
    assert gcs.wait_text("1 rally points", 3.0, since=mark) is not None
    assert [fields(m) for m in gcs.download(mission_type=rally_type)] == [fields(rally[0].to_int(0, mission_type=rally_type))]
    assert gcs.clear(mission_type=fence_type).type == M.MAV_MISSION_ACCEPTED
    assert gcs.download(mission_type=fence_type) == []
    assert gcs.upload(_mission_to(60.0)).type == M.MAV_MISSION_ACCEPTED
    assert gcs.clear(mission_type=M.MAV_MISSION_TYPE_ALL).type == M.MAV_MISSION_ACCEPTED
    assert all(gcs.download(mission_type=t) == [] for t in (M.MAV_MISSION_TYPE_MISSION, fence_type, rally_type))
