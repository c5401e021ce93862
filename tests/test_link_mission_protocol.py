"""link.handlers.missions over real UDP: every failure path, and atomic uploads, for missions, fences and rally points.

The adapter runs as a process; the ground station (link.gcs) talks to it. The
controller is the scripted stub of tests/link_harness.py over real zenoh
(missions accepted or refused as the test says); without it, uploads must
fail cleanly too.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import time

import pytest
from link_harness import HOME, LinkRig, fields, item
from pymavlink.dialects.v20 import common as M

from controller.transport import wire
from link.gcs import GroundStation, GroundStationError
from link.geodesy import Home
from link.mission.item import Item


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
    (item(1, M.MAV_CMD_DO_SET_SERVO, M.MAV_FRAME_MISSION), M.MAV_MISSION_UNSUPPORTED),
    (item(1, M.MAV_CMD_NAV_LOITER_TO_ALT), M.MAV_MISSION_UNSUPPORTED),
    (item(1, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, p1=3), M.MAV_MISSION_UNSUPPORTED),  # a fence item
    (item(1, M.MAV_CMD_NAV_RALLY_POINT), M.MAV_MISSION_UNSUPPORTED),
    (item(1, M.MAV_CMD_NAV_DELAY, M.MAV_FRAME_MISSION, p1=-1, p2=12, p3=30), M.MAV_MISSION_INVALID_PARAM1),
    (item(1, M.MAV_CMD_NAV_LOITER_TURNS, p1=2, p3=0.5), M.MAV_MISSION_INVALID_PARAM3),  # |radius| < 1 m
    (item(1, M.MAV_CMD_NAV_LOITER_TURNS, p1=0, p3=5), M.MAV_MISSION_INVALID_PARAM1),  # no turns
    (item(1, M.MAV_CMD_DO_JUMP, M.MAV_FRAME_MISSION, p1=1, p2=1.5), M.MAV_MISSION_INVALID_PARAM2),
    (item(1, M.MAV_CMD_DO_JUMP, M.MAV_FRAME_MISSION, p1=9, p2=1), M.MAV_MISSION_INVALID_PARAM1),  # past the end
    (item(1, M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_FRAME_MISSION, p1=2, p2=1.0), M.MAV_MISSION_INVALID_PARAM1),  # climb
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


def test_an_unknown_mission_type_is_unsupported_and_type_all_is_invalid_but_for_clear(rig):
    for mtype, result in ((7, M.MAV_MISSION_UNSUPPORTED), (M.MAV_MISSION_TYPE_ALL, M.MAV_MISSION_INVALID)):
        ack = rig.gcs.upload([item(0)] * 3, mission_type=mtype)
        assert ack is not None and ack.type == result and ack.mission_type == mtype
        with pytest.raises(GroundStationError, match="refused at MISSION_COUNT: " + M.enums["MAV_MISSION_RESULT"][
                result].name):
            rig.gcs.download(mission_type=mtype)
    ack = rig.gcs.clear(mission_type=7)
    assert ack is not None and ack.type == M.MAV_MISSION_UNSUPPORTED and ack.mission_type == 7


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


# ------------------------------------------------------------------ fence and rally (mission types 1, 2)
FENCE, RALLY = M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY


def vertex(north, east, count=4, cmd=M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION):
    """A fence vertex (an Item: the ground station numbers and sends it as MISSION_ITEM_INT of mission type FENCE)."""
    lat, lon, _ = Home(*HOME).to_geodetic(north, east, 0.0)
    return Item(cmd, M.MAV_FRAME_GLOBAL, (count, 0, 0, 0), lat, lon, 0.0, 0)


def good_fence():
    square = [vertex(n, e) for n, e in ((-60, -60), (-60, 60), (60, 60), (60, -60))]
    lat, lon, _ = Home(*HOME).to_geodetic(30, 30, 0.0)
    circle = Item(M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, M.MAV_FRAME_GLOBAL_INT, (8.5, 0, 0, 0), lat, lon, 0, 0)
    ret = Item(M.MAV_CMD_NAV_FENCE_RETURN_POINT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, (0, 0, 0, 0), HOME[0], HOME[1],
               12.0, 0)
    return square + [circle, ret]


def sent(items, mission_type):
    """The items as the ground station sends them: MISSION_ITEM_INT of ``mission_type``, sequence = index."""
    return [it.to_int(k, mission_type=mission_type) for k, it in enumerate(items)]


def rally_points(n=2):
    out = []
    for k in range(n):
        lat, lon, _ = Home(*HOME).to_geodetic(20.0 * (k + 1), -10.0, 0.0)
        out.append(Item(M.MAV_CMD_NAV_RALLY_POINT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, (0, 0, 0, 0), lat, lon,
                        15.0 + k, 0))
    return out


def test_fence_upload_download_clear_round_trip_and_the_controller_gets_zones(rig):
    rig.stub.fence_result = 0
    n = len(rig.stub.fences)
    asked = []

    def answer(req, times):
        asked.append((req.get_type(), req.mission_type))
        return [sent(good_fence(), FENCE)[req.seq]]

    ack = rig.gcs.upload(good_fence(), mission_type=FENCE, on_request=answer)
    assert ack is not None and ack.type == M.MAV_MISSION_ACCEPTED and ack.mission_type == FENCE
    assert asked == [("MISSION_REQUEST_INT", FENCE)] * 6
    got = rig.gcs.download(mission_type=FENCE)
    assert all(m.mission_type == FENCE for m in got)
    assert [fields(m) for m in got] == [fields(m) for m in sent(good_fence(), FENCE)]  # as sent, float32 as it travels
    req = rig.stub.fences[n]
    assert [(z[0], len(z[1]), z[2]) for z in req.zones] == [(True, 4, 0.0), (False, 1, 8.5)]
    assert req.zones[0][1][0] == pytest.approx((-60.0, -60.0), abs=1e-2)
    assert req.zones[1][1][0] == pytest.approx((30.0, 30.0), abs=1e-2)
    assert req.return_ned == pytest.approx((0.0, 0.0, -12.0), abs=1e-2)
    ack = rig.gcs.clear(mission_type=FENCE)
    assert ack is not None and ack.type == M.MAV_MISSION_ACCEPTED and ack.mission_type == FENCE
    assert rig.stub.fences[-1].encode() == wire.FenceRequest().encode()
    assert rig.gcs.download(mission_type=FENCE) == []


NAN_VERTEX = M.MAVLink_mission_item_message(1, 1, 1, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                                            0, 0, 4, 0, 0, 0, math.nan, HOME[1], 0, FENCE)  # seq 1: float x NaN


@pytest.mark.parametrize("bad, result, text", [
    (lambda f: [vertex(0, 0, 2), vertex(10, 0, 2)], M.MAV_MISSION_ERROR, "3 or more vertices, not 2"),
    (lambda f: f[:2] + [vertex(60, 60, 5)] + f[3:], M.MAV_MISSION_ERROR, "5-vertex polygon inside a 4-vertex"),
    (lambda f: f[:3] + f[4:], M.MAV_MISSION_ERROR, "after 3 of the 4 vertices"),  # one vertex missing
    (lambda f: f[:3], M.MAV_MISSION_ERROR, "ends after 3 of the 4 vertices"),  # the last one, at the end
    (lambda f: f[:1] + [NAN_VERTEX] + f[2:], M.MAV_MISSION_INVALID_PARAM5_X, "latitude nan"),
    (lambda f: [vertex(0, 0, 3, M.MAV_CMD_NAV_WAYPOINT)], M.MAV_MISSION_UNSUPPORTED, "not a fence item"),
    (lambda f: [vertex(1500, 0, 3), vertex(1510, 0, 3), vertex(1505, 9, 3)], M.MAV_MISSION_INVALID_PARAM5_X,
     "km from home"),
])
def test_a_bad_fence_is_refused_with_its_result_a_statustext_and_the_old_fence_intact(rig, bad, result, text):
    rig.stub.fence_result = 0
    assert rig.gcs.upload(good_fence(), mission_type=FENCE).type == M.MAV_MISSION_ACCEPTED
    before = [fields(m) for m in rig.gcs.download(mission_type=FENCE)]
    n = len(rig.stub.fences)
    items = bad(good_fence())
    mark = rig.gcs.seen.texts_heard
    ack = rig.gcs.upload(items, mission_type=FENCE)
    assert ack is not None and ack.type == result and ack.mission_type == FENCE, ack
    txt = rig.gcs.wait_text("fence upload refused: " + M.enums["MAV_MISSION_RESULT"][result].name, 2.0, since=mark)
    assert txt is not None and text in txt, txt
    assert len(rig.stub.fences) == n  # never offered to the controller
    assert [fields(m) for m in rig.gcs.download(mission_type=FENCE)] == before


def test_a_fence_the_controller_refuses_leaves_the_old_one(rig):
    rig.stub.fence_result = 0
    assert rig.gcs.upload(good_fence(), mission_type=FENCE).type == M.MAV_MISSION_ACCEPTED
    before = [fields(m) for m in rig.gcs.download(mission_type=FENCE)]
    rig.stub.fence_result = 4  # INVALID
    try:
        ack = rig.gcs.upload(good_fence()[:4], mission_type=FENCE)
        assert ack.type == M.MAV_MISSION_INVALID and ack.mission_type == FENCE
        assert rig.gcs.wait_text("fence refused by the controller: stub says no", 2.0, since=0) is not None
    finally:
        rig.stub.fence_result = 0
    assert [fields(m) for m in rig.gcs.download(mission_type=FENCE)] == before


def test_rally_upload_download_clear(rig):
    rig.stub.rally_result = 0
    ack = rig.gcs.upload(rally_points(3), mission_type=RALLY)
    assert ack is not None and ack.type == M.MAV_MISSION_ACCEPTED and ack.mission_type == RALLY
    got_f = rig.gcs.download(mission_type=RALLY, as_int=False)
    assert [m.get_type() for m in got_f] == ["MISSION_ITEM"] * 3 and all(m.mission_type == RALLY for m in got_f)
    assert [fields(m) for m in rig.gcs.download(mission_type=RALLY)] == [fields(m) for m in sent(rally_points(3), RALLY)]
    req = rig.stub.rallies[-1]
    assert len(req.points) == 3 and req.points[1] == pytest.approx((40.0, -10.0, -16.0), abs=1e-2)
    bad = dataclasses.replace(rally_points(1)[0], alt=math.nan)
    assert rig.gcs.upload([bad], mission_type=RALLY).type == M.MAV_MISSION_INVALID_PARAM7
    assert rig.gcs.upload(good_fence()[:1], mission_type=RALLY).type == M.MAV_MISSION_UNSUPPORTED  # a fence item
    assert rig.gcs.upload([rally_points(1)[0]] * 51, mission_type=RALLY).type == M.MAV_MISSION_NO_SPACE
    assert len(rig.gcs.download(mission_type=RALLY)) == 3  # all refused: the points in force stay
    assert rig.gcs.upload([], mission_type=RALLY).type == M.MAV_MISSION_ACCEPTED  # count 0: clear
    assert rig.stub.rallies[-1] == wire.RallyRequest() and rig.gcs.download(mission_type=RALLY) == []


def test_clear_all_types_at_once(rig):
    rig.stub.mission_result = rig.stub.fence_result = rig.stub.rally_result = 0
    assert rig.gcs.upload(good_mission()).type == M.MAV_MISSION_ACCEPTED
    assert rig.gcs.upload(good_fence(), mission_type=FENCE).type == M.MAV_MISSION_ACCEPTED
    assert rig.gcs.upload(rally_points(), mission_type=RALLY).type == M.MAV_MISSION_ACCEPTED
    ack = rig.gcs.clear(mission_type=M.MAV_MISSION_TYPE_ALL)
    assert ack is not None and ack.type == M.MAV_MISSION_ACCEPTED and ack.mission_type == M.MAV_MISSION_TYPE_ALL
    for mtype in (0, FENCE, RALLY):
        assert rig.gcs.download(mission_type=mtype) == []
    assert rig.stub.missions[-1].items == () and rig.stub.fences[-1].encode() == wire.FenceRequest().encode()
    assert rig.stub.rallies[-1] == wire.RallyRequest()
    # One type refused: the others are cleared, the ack is MAV_MISSION_ERROR (PX4's), and a STATUSTEXT says which.
    assert rig.gcs.upload(good_fence(), mission_type=FENCE).type == M.MAV_MISSION_ACCEPTED
    rig.stub.fence_result = 1
    try:
        ack = rig.gcs.clear(mission_type=M.MAV_MISSION_TYPE_ALL)
        assert ack.type == M.MAV_MISSION_ERROR
        assert rig.gcs.wait_text("clear: fence refused by the controller", 2.0, since=0) is not None
    finally:
        rig.stub.fence_result = 0
    assert len(rig.gcs.download(mission_type=FENCE)) == 6


def test_an_item_of_another_type_mid_upload_ends_it_with_an_error(rig):
    def mixed(req, times):
        return [sent(rally_points(2), RALLY)[1]] if req.seq == 1 else [sent(good_fence(), FENCE)[req.seq]]

    ack = rig.gcs.upload(good_fence(), mission_type=FENCE, on_request=mixed)
    assert ack is not None and ack.type == M.MAV_MISSION_ERROR and ack.mission_type == FENCE


def test_ignored_payload_items_are_announced_once_per_upload(rig):
    rig.stub.mission_result = 0
    items = [item(0, M.MAV_CMD_NAV_TAKEOFF, lat=0, lon=0, z=5.0),
             item(1, M.MAV_CMD_DO_SET_CAM_TRIGG_DIST, M.MAV_FRAME_MISSION, p1=20, lat=0, lon=0, z=0),
             item(2, M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, M.MAV_FRAME_MISSION, p1=-90, lat=0, lon=0, z=0),
             item(3),
             item(4, M.MAV_CMD_DO_SET_CAM_TRIGG_DIST, M.MAV_FRAME_MISSION, lat=0, lon=0, z=0),
             item(5, M.MAV_CMD_NAV_LAND, lat=0, lon=0, z=0)]
    for _ in range(2):
        mark = rig.gcs.seen.texts_heard
        assert rig.gcs.upload(items).type == M.MAV_MISSION_ACCEPTED
        rig.gcs.collect(1.0)
        texts = [t for t in list(rig.gcs.seen.statustext)[-(rig.gcs.seen.texts_heard - mark):] if "ignored" in t]
        assert texts == ["3 payload items ignored: DO_SET_CAM_TRIGG_DIST x2, DO_GIMBAL_MANAGER_PITCHYAW"]
    assert [w.kind.name for w in rig.stub.missions[-1].items] == ["TAKEOFF", "IGNORED", "IGNORED", "WAYPOINT",
                                                                   "IGNORED", "LAND"]


def test_a_restarted_controller_is_handed_the_fence_the_rally_points_and_the_mission_in_that_order(rig):
    from controller.model.enums import Mode

    rig.stub.mission_result = rig.stub.fence_result = rig.stub.rally_result = 0
    assert rig.gcs.upload(good_mission()).type == M.MAV_MISSION_ACCEPTED
    assert rig.gcs.upload(good_fence(), mission_type=FENCE).type == M.MAV_MISSION_ACCEPTED
    assert rig.gcs.upload(rally_points(), mission_type=RALLY).type == M.MAV_MISSION_ACCEPTED
    counts = (len(rig.stub.missions), len(rig.stub.fences), len(rig.stub.rallies))
    rig.stub.dead("controller")
    assert rig.gcs.wait("STATUSTEXT", 5.0, lambda m: m.text == "controller lost") is not None
    mark = rig.gcs.seen.texts_heard
    rig.stub.alive("controller")
    rig.gcs.collect(1.0)
    assert (len(rig.stub.missions), len(rig.stub.fences), len(rig.stub.rallies)) == counts  # not before its status
    rig.stub.status(1, 0.5, Mode.HOLD, False, 0)  # a restarted controller holds no mission
    rig.gcs.collect(2.0)
    texts = [t for t in list(rig.gcs.seen.statustext)[-(rig.gcs.seen.texts_heard - mark):] if "handed" in t]
    assert texts == ["fence handed to the restarted controller", "rally points handed to the restarted controller",
                     "mission handed to the restarted controller"]
    assert (len(rig.stub.missions), len(rig.stub.fences), len(rig.stub.rallies)) == tuple(c + 1 for c in counts)
    assert rig.stub.fences[-1].zones and len(rig.stub.rallies[-1].points) == 2 and rig.stub.missions[-1].items


def test_a_controller_whose_token_only_flickered_is_not_handed_the_mission_it_flies(rig):
    from controller.model.enums import Mode

    rig.stub.mission_result = 0
    assert rig.gcs.upload(good_mission()).type == M.MAV_MISSION_ACCEPTED
    mission_id = rig.stub.missions[-1].mission_id
    rig.stub.status(1, 1.0, Mode.MISSION, True, mission_id, 2, 1)
    counts = (len(rig.stub.missions), len(rig.stub.fences), len(rig.stub.rallies))
    rig.stub.dead("controller")
    assert rig.gcs.wait("STATUSTEXT", 5.0, lambda m: m.text == "controller lost") is not None
    mark = rig.gcs.seen.texts_heard
    rig.stub.alive("controller")
    rig.gcs.collect(0.5)
    rig.stub.status(2, 1.5, Mode.MISSION, True, mission_id, 3, 2)  # still flying ours: the same controller
    rig.gcs.collect(1.5)
    assert (len(rig.stub.missions), len(rig.stub.fences), len(rig.stub.rallies)) == counts
    assert not [t for t in list(rig.gcs.seen.statustext)[-(rig.gcs.seen.texts_heard - mark):] if "handed" in t]


# ------------------------------------------------------------------ fuzzing the three types in-process
class AnsweringRemote:
    """A controller link that answers every request at once (mostly ACCEPTED), decoding it with the wire schema."""

    def __init__(self, rng) -> None:
        self.rng = rng
        self.accepted: dict[type, object] = {}

    def request(self, payload: bytes, on_done, *, sim: bool = False) -> None:
        from controller.model.enums import Result

        req = wire.decode(payload)  # every request the adapter builds is a valid record
        result = Result.ACCEPTED if self.rng.random() < 0.8 else self.rng.choice(list(Result))
        if result == Result.ACCEPTED:
            self.accepted[type(req)] = req
        on_done(wire.Reply(result, "fuzz").encode(), "")

    def close(self) -> None:
        pass


def test_fuzzed_upload_sequences_of_every_type_keep_only_valid_plans():
    """Random uploads (counts, items of every command and type, NaN, out of order), in process: nothing raises,
    and what each type holds is exactly what passed every check and the controller took."""
    import random

    from link.adapter import Adapter
    from link.config import Endpoint, LinkConfig
    from link.mission.plans import PLAN_TYPES
    from link_harness import FUZZ_ITEM_COMMANDS

    rng = random.Random(10)
    remote = AnsweringRemote(rng)
    adapter = Adapter(LinkConfig(mavlink=Endpoint("udpin", "127.0.0.1", 0)), remote=remote)
    held = collections.Counter()
    gcs = M.MAVLink(None, 255, 190)
    home = Home(*HOME)
    sent = collections.Counter()
    try:
        for _ in range(3000):
            mtype = rng.choice([0, 0, 1, 1, 2, 2, 255, 9])
            n = rng.choice([0, 1, 2, 3, 4, 5, 6, rng.randrange(0, 600)])
            adapter.handle_datagram(gcs.mission_count_encode(1, 1, n, mtype).pack(gcs), ("127.0.0.1", 9))
            plausible = rng.random() < 0.4  # commands and frames of the type uploaded, mostly
            for seq in range(min(n, 8)):
                if rng.random() < 0.05:
                    seq = rng.randrange(0, 10)
                cmd = rng.choice(FUZZ_ITEM_COMMANDS + (rng.randrange(0, 65536),))
                frame = rng.choice([0, 2, 3, 5, 6, 1, 10, rng.randrange(0, 30)])
                if plausible and mtype == 2:
                    cmd, frame = M.MAV_CMD_NAV_RALLY_POINT, rng.choice([0, 3, 5, 6])
                elif plausible and mtype == 1:
                    cmd = rng.choice([M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION])
                    frame = rng.choice([0, 3, 5, 6])
                north, east = rng.uniform(-300, 300), rng.uniform(-300, 300)
                lat, lon, _ = home.to_geodetic(north, east, 0.0)
                p = [rng.choice([0.0, 1.0, 3.0, 4.0, -1.0, math.nan, rng.uniform(-50, 50)]) for _ in range(4)]
                if plausible and mtype == 1:
                    p[0] = float(n) if cmd in (5001, 5002) or rng.random() < 0.2 else rng.uniform(1, 50)
                z = rng.choice([0.0, 10.0, math.nan, -5.0, 400.0] + [10.0, 20.0] * plausible)
                if rng.random() < 0.5:
                    msg = gcs.mission_item_int_encode(1, 1, seq, frame, cmd, 0, 1, *p, int(lat * 1e7), int(lon * 1e7),
                                                      z, rng.choice([mtype, mtype, 0, 1, 2]))
                else:
                    msg = gcs.mission_item_encode(1, 1, seq, frame, cmd, 0, 1, *p, rng.choice([lat, math.nan]), lon,
                                                  z, rng.choice([mtype, mtype, 0, 1, 2]))
                adapter.handle_datagram(msg.pack(gcs), ("127.0.0.1", 9))
                sent[mtype] += 1
            if rng.random() < 0.05:
                adapter.handle_datagram(gcs.mission_clear_all_encode(1, 1, rng.choice([0, 1, 2, 255])).pack(gcs),
                                        ("127.0.0.1", 9))
            adapter.missions.upload = None  # the next sequence starts afresh
            for mtype, plan in adapter.missions.plans.items():  # what is held passed every check, and was taken
                kind = PLAN_TYPES[mtype]
                assert all(kind.check(it, plan.items[:k]).accepted for k, it in enumerate(plan.items)), mtype
                if plan.items:
                    held[mtype] += 1
                    conv = kind.convert(list(plan.items), home, 0.0, (0.0, 0.0))
                    assert conv.result == M.MAV_MISSION_ACCEPTED and conv.request.encode() == plan.request.encode()
                    assert remote.accepted[type(plan.request)].encode() == plan.request.encode()
        assert adapter.stats.handler_errors == 0
        results = adapter.missions.results
        assert results.get(M.MAV_MISSION_ACCEPTED, 0) > 100 and results.get(M.MAV_MISSION_ERROR, 0) > 10
        assert min(held[t] for t in PLAN_TYPES) > 10, held  # every type held something a while
        print(f"\nfuzzed uploads: items sent by type {dict(sent)}; acks {dict(sorted(results.items()))}; "
              f"sequences with a plan held, by type {dict(held)}")
    finally:
        adapter.close()
