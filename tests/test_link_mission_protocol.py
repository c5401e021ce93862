"""link.mission_protocol over real UDP: every failure path, and atomic uploads.

The adapter runs as a process; a pymavlink ground station talks to it. The
controller is the scripted stub of tests/link_harness.py over real zenoh
(missions accepted or refused as the test says); without it, uploads must
fail cleanly too.
"""

from __future__ import annotations

import math
import time

import pytest
from link_harness import LinkRig, collect, download, drain, recv, upload
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as M
HOME = (47.397742, 8.545594, 488.0)
REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    r = LinkRig(tmp_path_factory.mktemp("missions"), stub=True)
    yield r
    r.close()


def item(seq, cmd=M.MAV_CMD_NAV_WAYPOINT, frame=REL, p1=0.0, p2=0.0, p3=0.0, p4=math.nan,
         lat=HOME[0] + 0.0001, lon=HOME[1], z=10.0, as_int=True):
    if as_int:
        x = int(round(lat * 1e7)) if frame != M.MAV_FRAME_LOCAL_NED else int(round(lat * 1e4))
        y = int(round(lon * 1e7)) if frame != M.MAV_FRAME_LOCAL_NED else int(round(lon * 1e4))
        return M.MAVLink_mission_item_int_message(1, 1, seq, frame, cmd, 0, 1, p1, p2, p3, p4, x, y, z, 0)
    return M.MAVLink_mission_item_message(1, 1, seq, frame, cmd, 0, 1, p1, p2, p3, p4, lat, lon, z, 0)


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


def fields(m):
    d = m.to_dict()
    for k in ("mavpackettype", "target_system", "target_component"):
        d.pop(k, None)
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in d.items()}


def test_upload_download_round_trip_and_wire_conversion(rig):
    rig.stub.mission_result = 0
    n_before = len(rig.stub.missions)
    ack = upload(rig.conn, good_mission())
    assert ack is not None and ack.type == M.MAV_MISSION_ACCEPTED
    got = download(rig.conn)
    assert [fields(a) for a in got] == [fields(b) for b in good_mission()]
    # Float download of the same mission: degrees.
    got_f = download(rig.conn, as_int=False)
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
    assert upload(rig.conn, good_mission()).type == M.MAV_MISSION_ACCEPTED
    before = [fields(m) for m in download(rig.conn)]
    rig.stub.mission_result = 1  # DENIED (e.g. unreachable from where the vehicle is)
    try:
        other = [item(0, M.MAV_CMD_NAV_TAKEOFF, lat=0, lon=0, z=3.0)]
        ack = upload(rig.conn, other)
        assert ack is not None and ack.type == M.MAV_MISSION_DENIED
        assert recv(rig.conn, "STATUSTEXT", 2.0, lambda m: "refused" in m.text) is not None
    finally:
        rig.stub.mission_result = 0
    assert [fields(m) for m in download(rig.conn)] == before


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
    (item(1, lat=HOME[0] + 0.2), M.MAV_MISSION_INVALID_PARAM5_X),  # 22 km from home
    (item(1, lon=HOME[1] + 0.3), M.MAV_MISSION_INVALID_PARAM6_Y),
    (item(1, z=-5.0), M.MAV_MISSION_INVALID_PARAM7),  # below home
    (item(1, M.MAV_CMD_NAV_TAKEOFF, z=0.0), M.MAV_MISSION_INVALID_PARAM7),
])
def test_bad_item_refused_with_its_result_and_mission_untouched(rig, bad, result):
    rig.stub.mission_result = 0
    if not download(rig.conn):
        assert upload(rig.conn, good_mission()).type == M.MAV_MISSION_ACCEPTED
    before = [fields(m) for m in download(rig.conn)]
    n = len(rig.stub.missions)
    ack = upload(rig.conn, [good_mission()[0], bad, item(2, M.MAV_CMD_NAV_LAND, lat=0, lon=0, z=0.0)])
    assert ack is not None and ack.type == result, mavutil.mavlink.enums["MAV_MISSION_RESULT"][ack.type].name
    assert len(rig.stub.missions) == n  # never offered to the controller
    assert [fields(m) for m in download(rig.conn)] == before


def test_too_many_items_is_no_space(rig):
    drain(rig.conn)
    rig.conn.mav.mission_count_send(1, 1, 60000, 0)
    ack = recv(rig.conn, "MISSION_ACK", 2.0)
    assert ack is not None and ack.type == M.MAV_MISSION_NO_SPACE


def test_out_of_order_and_duplicate_items_are_re_requested_not_taken(rig):
    items = good_mission()
    drain(rig.conn)
    rig.conn.mav.mission_count_send(1, 1, len(items), 0)
    assert recv(rig.conn, "MISSION_REQUEST_INT", 2.0).seq == 0
    rig.conn.mav.send(items[0])
    assert recv(rig.conn, "MISSION_REQUEST_INT", 2.0).seq == 1
    rig.conn.mav.send(items[3])  # out of order: ask again for 1
    assert recv(rig.conn, "MISSION_REQUEST_INT", 2.0).seq == 1
    rig.conn.mav.send(items[0])  # duplicate: ignored (no new request for it)
    rig.conn.mav.send(items[1])
    seqs = [m.seq for m in collect(rig.conn, 0.2, "MISSION_REQUEST_INT")]
    assert seqs and seqs[0] == 2 and 0 not in seqs
    for s in range(2, len(items)):
        rig.conn.mav.send(items[s])
    ack = recv(rig.conn, "MISSION_ACK", 3.0)
    assert ack is not None and ack.type == M.MAV_MISSION_ACCEPTED


def test_client_vanishing_mid_upload_is_retried_then_cancelled(rig):
    rig.stub.mission_result = 0
    assert upload(rig.conn, good_mission()).type == M.MAV_MISSION_ACCEPTED
    before = [fields(m) for m in download(rig.conn)]
    drain(rig.conn)
    rig.conn.mav.mission_count_send(1, 1, 5, 0)
    assert recv(rig.conn, "MISSION_REQUEST_INT", 2.0).seq == 0
    rig.conn.mav.send(good_mission()[0])
    t0 = time.monotonic()
    msgs = collect(rig.conn, 3.5, ["MISSION_REQUEST_INT", "MISSION_ACK"])
    reqs = [m for m in msgs if m.get_type() == "MISSION_REQUEST_INT"]
    acks = [m for m in msgs if m.get_type() == "MISSION_ACK"]
    assert [m.seq for m in reqs] == [1] * 6  # the request and 5 retries
    assert len(acks) == 1 and acks[0].type == M.MAV_MISSION_OPERATION_CANCELLED
    assert time.monotonic() - t0 > 1.0
    assert [fields(m) for m in download(rig.conn)] == before


def test_legacy_mission_item_is_answered_with_mission_request(rig):
    items = [item(0, M.MAV_CMD_NAV_TAKEOFF, lat=0, lon=0, z=4.0, as_int=False),
             item(1, lat=HOME[0] + 0.0001, lon=HOME[1], z=4.0, as_int=False),
             item(2, M.MAV_CMD_NAV_LAND, lat=0, lon=0, z=0.0, as_int=False)]
    drain(rig.conn)
    rig.conn.mav.mission_count_send(1, 1, 3, 0)
    assert recv(rig.conn, "MISSION_REQUEST_INT", 2.0).seq == 0
    rig.conn.mav.send(items[0])
    m = recv(rig.conn, ["MISSION_REQUEST", "MISSION_REQUEST_INT"], 2.0)
    assert m.get_type() == "MISSION_REQUEST" and m.seq == 1
    rig.conn.mav.send(items[1])
    assert recv(rig.conn, ["MISSION_REQUEST", "MISSION_REQUEST_INT"], 2.0).get_type() == "MISSION_REQUEST"
    rig.conn.mav.send(items[2])
    assert recv(rig.conn, "MISSION_ACK", 2.0).type == M.MAV_MISSION_ACCEPTED
    got = download(rig.conn, as_int=False)
    assert got[1].x == pytest.approx(HOME[0] + 0.0001, abs=1e-5)


def test_second_client_is_denied_while_an_upload_runs(rig):
    drain(rig.conn)
    rig.conn.mav.mission_count_send(1, 1, 3, 0)
    assert recv(rig.conn, "MISSION_REQUEST_INT", 2.0) is not None
    # A second ground station, on its own port, talking to the adapter directly.
    other = mavutil.mavlink_connection("udpout:%s:%d" % rig.link_address(), source_system=254,
                                       source_component=190, dialect="common")
    try:
        other.mav.mission_count_send(1, 1, 2, 0)
        ack = recv(other, "MISSION_ACK", 2.0)
        assert ack is not None and ack.type == M.MAV_MISSION_DENIED and ack.target_system == 254
    finally:
        other.close()
        rig.conn.mav.mission_ack_send(1, 1, M.MAV_MISSION_OPERATION_CANCELLED, 0)  # end ours
    # Ours was cancelled by its ack: a new upload starts at once.
    assert upload(rig.conn, good_mission()).type == M.MAV_MISSION_ACCEPTED


@pytest.mark.parametrize("mtype", [M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY])
def test_fence_and_rally_are_unsupported(rig, mtype):
    for send in (lambda: rig.conn.mav.mission_count_send(1, 1, 3, mtype),
                 lambda: rig.conn.mav.mission_request_list_send(1, 1, mtype),
                 lambda: rig.conn.mav.mission_clear_all_send(1, 1, mtype)):
        drain(rig.conn)
        send()
        ack = recv(rig.conn, "MISSION_ACK", 2.0)
        assert ack is not None and ack.type == M.MAV_MISSION_UNSUPPORTED and ack.mission_type == mtype


def test_partial_write_is_unsupported(rig):
    drain(rig.conn)
    rig.conn.mav.mission_write_partial_list_send(1, 1, 1, 2, 0)
    assert recv(rig.conn, "MISSION_ACK", 2.0).type == M.MAV_MISSION_UNSUPPORTED


def test_download_of_a_missing_item_is_invalid_sequence(rig):
    drain(rig.conn)
    rig.conn.mav.mission_request_int_send(1, 1, 4000, 0)
    assert recv(rig.conn, "MISSION_ACK", 2.0).type == M.MAV_MISSION_INVALID_SEQUENCE


def test_clear_and_count_zero(rig):
    rig.stub.mission_result = 0
    assert upload(rig.conn, good_mission()).type == M.MAV_MISSION_ACCEPTED
    drain(rig.conn)
    rig.conn.mav.mission_clear_all_send(1, 1, 0)
    assert recv(rig.conn, "MISSION_ACK", 2.0).type == M.MAV_MISSION_ACCEPTED
    assert rig.stub.missions[-1].items == ()
    assert download(rig.conn) == []
    assert upload(rig.conn, good_mission()).type == M.MAV_MISSION_ACCEPTED
    assert upload(rig.conn, []).type == M.MAV_MISSION_ACCEPTED  # count 0 = clear
    assert download(rig.conn) == []


def test_progress_becomes_mission_current_and_item_reached(rig):
    from controller.model.enums import Mode

    rig.stub.mission_result = 0
    assert upload(rig.conn, good_mission()).type == M.MAV_MISSION_ACCEPTED
    req = rig.stub.missions[-1]
    drain(rig.conn)
    # The controller reports indices into its items (7 of them: seq 1..7).
    for k, (cur, reached) in enumerate([(0, -1), (2, 1), (4, 3), (6, 6)]):
        rig.stub.status(k, 1.0 + k, Mode.MISSION, True, req.mission_id, cur, reached)
        time.sleep(0.15)
    msgs = collect(rig.conn, 1.0, ["MISSION_ITEM_REACHED", "MISSION_CURRENT"])
    reached = [m.seq for m in msgs if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == [1, 2, 3, 4, 5, 6, 7]  # every item, in order, not home
    cur = [m for m in msgs if m.get_type() == "MISSION_CURRENT"]
    assert cur and cur[-1].seq == 7 and cur[-1].total == 8
    assert cur[-1].mission_state == M.MISSION_STATE_COMPLETE


def test_no_controller_means_mission_error(tmp_path):
    r = LinkRig(tmp_path)
    try:
        ack = upload(r.conn, [item(0, M.MAV_CMD_NAV_TAKEOFF, lat=0, lon=0, z=3.0)])
        assert ack is not None and ack.type == M.MAV_MISSION_ERROR
        assert download(r.conn) == []
    finally:
        r.close()
