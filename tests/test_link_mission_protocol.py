"""link.handlers.missions over real UDP: every failure path, and atomic uploads.

The adapter runs as a process; the ground station (link.gcs) talks to it. The
controller is the scripted stub of tests/link_harness.py over real zenoh
(missions accepted or refused as the test says); without it, uploads must
fail cleanly too.
"""

from __future__ import annotations

import collections
import math
import time

import pytest
from link_harness import HOME, LinkRig, fields, item
from pymavlink.dialects.v20 import common as M

from link.gcs import GroundStation, GroundStationError


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    r = LinkRig(tmp_path_factory.mktemp("missions"), stub=True)
    yield r
    r.close()


def good_mission():
    return [
        item(0, M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL_INT, lat=HOME[0], lon=HOME[1], z=HOME[2]),  # home
        item(1, M.MAV_CMD_NAV_TAKEOFF, lat=0, lon=0, z=5.0),
        item(2, M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_FRAME_MISSION, p1=1, p2=3.0, lat=0, lon=0, z=0),
        item(3, lat=HOME[0] + 0.0002, lon=HOME[1] + 0.0001, z=8.0),
        item(4, M.MAV_CMD_NAV_SPLINE_WAYPOINT, lat=HOME[0] + 0.0001, lon=HOME[1] + 0.0002, z=8.0),
        item(5, M.MAV_CMD_NAV_LOITER_TIME, p1=2.0, z=8.0),
        item(6, M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_LOCAL_NED, lat=3.5, lon=-2.25, z=-6.0),
        item(7, M.MAV_CMD_NAV_LAND, lat=0, lon=0, z=0.0),
    ]


def test_upload_download_round_trip_and_wire_conversion(rig):
    rig.stub.mission_result = 0
    n_before = len(rig.stub.missions)
    ack = rig.gcs.upload(good_mission())
    assert ack is not None and ack.type == M.MAV_MISSION_ACCEPTED
    got = rig.gcs.download()
    assert [fields(a) for a in got] == [fields(b) for b in good_mission()]
    # Float download of the same mission: degrees.
    got_f = rig.gcs.download(as_int=False)
    assert got_f[3].x == pytest.approx(HOME[0] + 0.0002, abs=1e-5) and got_f[6].x == pytest.approx(3.5)
    # What the controller got: NED about home, home entry not flown, hold time turned into a loiter.
    req = rig.stub.missions[n_before]
    kinds = [(i.kind.name, i.seq) for i in req.items]
    assert kinds == [("TAKEOFF", 1), ("CHANGE_SPEED", 2), ("WAYPOINT", 3), ("SPLINE_WAYPOINT", 4),
                     ("LOITER_TIME", 5), ("WAYPOINT", 6), ("LAND", 7)]
    wp = req.items[2]
    assert wp.pos_ned[0] == pytest.approx(22.24, abs=0.05) and wp.pos_ned[1] == pytest.approx(7.53, abs=0.05)
    assert wp.pos_ned[2] == pytest.approx(-8.0, abs=0.01)
    assert req.items[0].pos_ned[2] == pytest.approx(-5.0, abs=1e-3)
    assert req.items[1].param == 3.0 and req.items[4].param == 2.0
    assert req.items[5].pos_ned == pytest.approx((3.5, -2.25, -6.0))
    assert req.items[6].pos_ned[:2] == pytest.approx(req.items[5].pos_ned[:2])  # land "here"
    assert req.mission_id != 0


def test_refused_by_controller_leaves_the_mission_untouched(rig):
    rig.stub.mission_result = 0
    assert rig.gcs.upload(good_mission()).type == M.MAV_MISSION_ACCEPTED
    before = [fields(m) for m in rig.gcs.download()]
    rig.stub.mission_result = 1  # DENIED (e.g. unreachable from where the vehicle is)
    try:
        other = [item(0, M.MAV_CMD_NAV_TAKEOFF, lat=0, lon=0, z=3.0)]
        ack = rig.gcs.upload(other)
        assert ack is not None and ack.type == M.MAV_MISSION_DENIED
        assert rig.gcs.wait("STATUSTEXT", 2.0, lambda m: "refused" in m.text) is not None
    finally:
        rig.stub.mission_result = 0
    assert [fields(m) for m in rig.gcs.download()] == before


@pytest.mark.parametrize("bad, result", [
    (item(1, M.MAV_CMD_NAV_RETURN_TO_LAUNCH), M.MAV_MISSION_UNSUPPORTED),
    (item(1, M.MAV_CMD_DO_JUMP, M.MAV_FRAME_MISSION), M.MAV_MISSION_UNSUPPORTED),
    (item(1, frame=M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT), M.MAV_MISSION_UNSUPPORTED_FRAME),
    (item(1, frame=M.MAV_FRAME_BODY_FRD), M.MAV_MISSION_UNSUPPORTED_FRAME),
    (item(1, lat=math.nan, as_int=False), M.MAV_MISSION_INVALID_PARAM5_X),
    (item(1, lat=91.0), M.MAV_MISSION_INVALID_PARAM5_X),
    (item(1, lon=-181.0), M.MAV_MISSION_INVALID_PARAM6_Y),
    (item(1, lon=math.inf, as_int=False), M.MAV_MISSION_INVALID_PARAM6_Y),
    (item(1, z=math.nan), M.MAV_MISSION_INVALID_PARAM7),
    (item(1, M.MAV_CMD_NAV_LOITER_TIME, p1=-1.0), M.MAV_MISSION_INVALID_PARAM1),
    (item(1, M.MAV_CMD_NAV_LOITER_TIME, p1=math.nan), M.MAV_MISSION_INVALID_PARAM1),
    (item(1, p4=1000.0), M.MAV_MISSION_INVALID_PARAM4),
    (item(1, M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_FRAME_MISSION, p1=1, p2=0.0), M.MAV_MISSION_INVALID_PARAM2),
    (item(1, M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_FRAME_MISSION, p1=7, p2=2.0), M.MAV_MISSION_INVALID_PARAM1),
    (item(1, M.MAV_CMD_NAV_LOITER_TIME, p1=4000.0), M.MAV_MISSION_INVALID_PARAM1),  # over the 3600 s hold
    (item(1, M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_FRAME_MISSION, p1=1, p2=20.0), M.MAV_MISSION_INVALID_PARAM2),  # > 15 m/s
    (item(1, lat=HOME[0] + 0.2), M.MAV_MISSION_INVALID_PARAM5_X),  # 22 km from home
    (item(1, lon=HOME[1] + 0.3), M.MAV_MISSION_INVALID_PARAM6_Y),
    (item(1, lat=HOME[0] + 0.012), M.MAV_MISSION_INVALID_PARAM5_X),  # 1.3 km: beyond the 1 km range
    (item(1, lon=HOME[1] + 0.018), M.MAV_MISSION_INVALID_PARAM6_Y),  # 1.4 km east
    (item(1, z=400.0), M.MAV_MISSION_INVALID_PARAM7),  # above the 300 m ceiling
    (item(1, z=-5.0), M.MAV_MISSION_INVALID_PARAM7),  # below home
    (item(1, M.MAV_CMD_NAV_TAKEOFF, z=0.0), M.MAV_MISSION_INVALID_PARAM7),
])
def test_bad_item_refused_with_its_result_and_mission_untouched(rig, bad, result):
    rig.stub.mission_result = 0
    if not rig.gcs.download():
        assert rig.gcs.upload(good_mission()).type == M.MAV_MISSION_ACCEPTED
    before = [fields(m) for m in rig.gcs.download()]
    n = len(rig.stub.missions)
    ack = rig.gcs.upload([good_mission()[0], bad, item(2, M.MAV_CMD_NAV_LAND, lat=0, lon=0, z=0.0)])
    assert ack is not None and ack.type == result, M.enums["MAV_MISSION_RESULT"][ack.type].name
    assert len(rig.stub.missions) == n  # never offered to the controller
    assert [fields(m) for m in rig.gcs.download()] == before


def test_too_many_items_is_no_space(rig):
    ack = rig.gcs.upload([item(0)] * 60000)  # refused on the count alone
    assert ack is not None and ack.type == M.MAV_MISSION_NO_SPACE


def test_out_of_order_and_duplicate_items_are_re_requested_not_taken(rig):
    items = good_mission()
    asked = []

    def answer(req, n):
        asked.append(req.seq)
        if req.seq == 1 and n == 1:
            return [items[3]]  # out of order: it asks again for 1
        if req.seq == 1:
            return [items[0], items[1]]  # a duplicate of 0 first: ignored (no new request for it)
        return [items[req.seq]]

    ack = rig.gcs.upload(items, on_request=answer)
    assert ack is not None and ack.type == M.MAV_MISSION_ACCEPTED
    assert asked[:3] == [0, 1, 1] and asked.count(0) == 1 and asked[3] == 2
    assert [fields(m) for m in rig.gcs.download()] == [fields(m) for m in items]  # what was meant, nothing else


def test_client_vanishing_mid_upload_is_retried_then_cancelled(rig):
    rig.stub.mission_result = 0
    assert rig.gcs.upload(good_mission()).type == M.MAV_MISSION_ACCEPTED
    before = [fields(m) for m in rig.gcs.download()]
    asked = collections.Counter()

    def vanish_after_the_first(req, n):
        asked[req.seq] += 1
        return [good_mission()[0]] if req.seq == 0 else []  # then silence

    t0 = time.monotonic()
    ack = rig.gcs.upload(good_mission()[:5], on_request=vanish_after_the_first)
    assert ack is not None and ack.type == M.MAV_MISSION_OPERATION_CANCELLED
    assert asked == {0: 1, 1: 6}  # the request and 5 retries
    assert time.monotonic() - t0 > 1.0
    assert [fields(m) for m in rig.gcs.download()] == before


def test_legacy_mission_item_is_answered_with_mission_request(rig):
    items = [item(0, M.MAV_CMD_NAV_TAKEOFF, lat=0, lon=0, z=4.0, as_int=False),
             item(1, lat=HOME[0] + 0.0001, lon=HOME[1] - 0.0001, z=4.0, as_int=False),
             item(2, M.MAV_CMD_NAV_LAND, lat=math.nan, lon=math.nan, z=math.nan, as_int=False)]
    asked = []

    def answer(req, n):
        asked.append((req.seq, req.get_type()))
        return [items[req.seq]]

    assert rig.gcs.upload(items, on_request=answer).type == M.MAV_MISSION_ACCEPTED
    assert asked == [(0, "MISSION_REQUEST_INT"), (1, "MISSION_REQUEST"), (2, "MISSION_REQUEST")]
    got = rig.gcs.download(as_int=False)
    assert got[1].x == pytest.approx(HOME[0] + 0.0001, abs=1e-5)
    assert [fields(m) for m in got] == [fields(m) for m in items]  # downloaded as sent, to the bit


def test_second_client_is_denied_while_an_upload_runs(rig):
    theirs = []

    def meanwhile(req, n):
        # Ours is running: a second ground station, on its own port, talking to the adapter directly.
        with GroundStation("udpout:%s:%d" % rig.link_address(), source_system=254) as other:
            theirs.append(other.upload([item(0), item(1)], retries=0))
        return [M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_OPERATION_CANCELLED, 0)]  # end ours

    assert rig.gcs.upload([item(0), item(1), item(2)], on_request=meanwhile, retries=0) is None
    ack = theirs[0]
    assert ack is not None and ack.type == M.MAV_MISSION_DENIED and ack.target_system == 254
    # Ours was cancelled by its ack: a new upload starts at once.
    assert rig.gcs.upload(good_mission()).type == M.MAV_MISSION_ACCEPTED


@pytest.mark.parametrize("mtype", [M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY])
def test_fence_and_rally_are_unsupported(rig, mtype):
    for ack in (rig.gcs.upload([item(0)] * 3, mission_type=mtype), rig.gcs.clear(mission_type=mtype)):
        assert ack is not None and ack.type == M.MAV_MISSION_UNSUPPORTED and ack.mission_type == mtype
    with pytest.raises(GroundStationError, match="refused at MISSION_COUNT: MAV_MISSION_UNSUPPORTED"):
        rig.gcs.download(mission_type=mtype)


def test_partial_write_is_unsupported(rig):
    rig.gcs.drain()
    rig.gcs.mav.mission_write_partial_list_send(1, 1, 1, 2, 0)
    assert rig.gcs.wait("MISSION_ACK", 2.0).type == M.MAV_MISSION_UNSUPPORTED


def test_download_of_a_missing_item_is_invalid_sequence(rig):
    rig.gcs.drain()
    rig.gcs.mav.mission_request_int_send(1, 1, 4000, 0)
    assert rig.gcs.wait("MISSION_ACK", 2.0).type == M.MAV_MISSION_INVALID_SEQUENCE


def test_clear_and_count_zero(rig):
    rig.stub.mission_result = 0
    assert rig.gcs.upload(good_mission()).type == M.MAV_MISSION_ACCEPTED
    assert rig.gcs.clear().type == M.MAV_MISSION_ACCEPTED
    assert rig.stub.missions[-1].items == ()
    assert rig.gcs.download() == []
    assert rig.gcs.upload(good_mission()).type == M.MAV_MISSION_ACCEPTED
    assert rig.gcs.upload([]).type == M.MAV_MISSION_ACCEPTED  # count 0 = clear
    assert rig.gcs.download() == []


def test_progress_becomes_mission_current_and_item_reached(rig):
    from controller.model.enums import Mode

    rig.stub.mission_result = 0
    assert rig.gcs.upload(good_mission()).type == M.MAV_MISSION_ACCEPTED
    req = rig.stub.missions[-1]
    rig.gcs.drain()
    # The controller reports indices into its items (7 of them: seq 1..7).
    for k, (cur, reached) in enumerate([(0, -1), (2, 1), (4, 3), (6, 6)]):
        rig.stub.status(k, 1.0 + k, Mode.MISSION, True, req.mission_id, cur, reached)
        time.sleep(0.15)
    msgs = rig.gcs.collect(1.0, ["MISSION_ITEM_REACHED", "MISSION_CURRENT"])
    reached = [m.seq for m in msgs if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == [1, 2, 3, 4, 5, 6, 7]  # every item, in order, not home
    cur = [m for m in msgs if m.get_type() == "MISSION_CURRENT"]
    assert cur and cur[-1].seq == 7 and cur[-1].total == 8
    assert cur[-1].mission_state == M.MISSION_STATE_COMPLETE


def test_no_controller_means_mission_error(tmp_path):
    r = LinkRig(tmp_path)
    try:
        ack = r.gcs.upload([item(0, M.MAV_CMD_NAV_TAKEOFF, lat=0, lon=0, z=3.0)])
        assert ack is not None and ack.type == M.MAV_MISSION_ERROR
        assert r.gcs.download() == []
    finally:
        r.close()
