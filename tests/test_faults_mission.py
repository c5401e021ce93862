"""Mission protocol faults against the real stack, while a mission is being flown.

Simulator, controller and adapter are real processes. A mission is uploaded,
the vehicle armed and the mission started (it loiters 10 minutes at its
third target, so it is still running throughout). Then each fault: dropped,
duplicated and out-of-order items, a client that vanishes mid-upload, NaN and
out-of-range coordinates, too many items, a mission unreachable from where
the vehicle is (the controller's own check). Each must get its
MAV_MISSION_RESULT, and afterwards the running mission must be untouched:
downloaded it is the same, the vehicle is still in AUTO.MISSION and the
current item has not gone back. The recoverable faults (a dropped item that
the retry brings, duplicates, out of order) end ACCEPTED with exactly what
was sent; that upload then becomes the mission (the same items again, so
the flight goes on).
"""

from __future__ import annotations

import collections
import math

import pytest
from link_harness import HOME, fields, ground_station, item, stack, wait_ready
from pymavlink.dialects.v20 import common as M

from link import modes

pytestmark = pytest.mark.faults

AUTO_MISSION = modes.pack(modes.MAIN_AUTO, modes.SUB_MISSION)
OUTCOMES: collections.Counter = collections.Counter()


def running_mission():
    return [
        item(0, M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL_INT, lat=HOME[0], lon=HOME[1], z=HOME[2]),
        item(1, M.MAV_CMD_NAV_TAKEOFF, lat=0, lon=0, z=4.0),
        item(2, lat=HOME[0] + 0.00003, lon=HOME[1], z=4.0),
        item(3, M.MAV_CMD_NAV_LOITER_TIME, p1=600.0, lat=HOME[0] + 0.00003, lon=HOME[1] + 0.00003, z=4.0),
        item(4, M.MAV_CMD_NAV_LAND, lat=0, lon=0, z=0.0),
    ]


@pytest.fixture(scope="module")
def flying(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mission-faults")
    with stack(tmp, speed=1.0) as s:
        gcs = ground_station(s.gcs_port)
        try:
            wait_ready(gcs, s.procs["link"])
            s.gcs = gcs
            gcs.upload(running_mission(), check=True)
            gcs.arm(check=True)
            gcs.start_mission(check=True)
            s.reference = [fields(m) for m in gcs.download()]
            assert gcs.wait("MISSION_CURRENT", 60.0, lambda m: m.seq >= 3) is not None  # loitering
            yield s
            print(f"\nmission faults: outcomes {dict(OUTCOMES)}")
        finally:
            gcs.close()


def untouched(s) -> int:
    """Assert the running mission is as it was; return the current item."""
    gcs = s.gcs
    assert [fields(m) for m in gcs.download()] == s.reference
    hb = gcs.wait("HEARTBEAT", 4.0, lambda m: m.custom_mode == AUTO_MISSION)  # (one may predate a restart)
    assert hb is not None and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    cur = gcs.wait("MISSION_CURRENT", 3.0)
    assert cur is not None
    return cur.seq


def result_name(r):
    return M.enums["MAV_MISSION_RESULT"][r].name


def _bad(bad_item, result, s):
    items = running_mission()
    items[2] = bad_item
    before = untouched(s)
    ack = s.gcs.upload(items)
    assert ack is not None and ack.type == result, result_name(ack.type) if ack else "no ack"
    OUTCOMES[result_name(result)] += 1
    assert untouched(s) >= before


@pytest.mark.parametrize("bad, result", [
    (item(2, lat=math.nan, as_int=False), M.MAV_MISSION_INVALID_PARAM5_X),
    (item(2, lon=math.nan, as_int=False), M.MAV_MISSION_INVALID_PARAM6_Y),
    (item(2, lat=math.inf, as_int=False), M.MAV_MISSION_INVALID_PARAM5_X),
    (item(2, z=math.nan), M.MAV_MISSION_INVALID_PARAM7),
    (item(2, z=-math.inf), M.MAV_MISSION_INVALID_PARAM7),
    (item(2, lat=95.0), M.MAV_MISSION_INVALID_PARAM5_X),
    (item(2, lon=200.0), M.MAV_MISSION_INVALID_PARAM6_Y),
    (item(2, lat=HOME[0] + 0.5), M.MAV_MISSION_INVALID_PARAM5_X),  # 55 km away
    (item(2, z=-20.0), M.MAV_MISSION_INVALID_PARAM7),  # below home
    (item(2, M.MAV_CMD_NAV_LOITER_TIME, p1=math.nan), M.MAV_MISSION_INVALID_PARAM1),
], ids=["lat-nan", "lon-nan", "lat-inf", "alt-nan", "alt-minus-inf", "lat-95", "lon-200", "55-km",
        "below-home", "hold-nan"])
def test_bad_coordinates_refused_running_mission_untouched(flying, bad, result):
    _bad(bad, result, flying)


def test_too_many_items_is_no_space(flying):
    before = untouched(flying)
    for count in (501, 60000, 65535):
        ack = flying.gcs.upload([item(0)] * count)  # refused on the count alone
        assert ack is not None and ack.type == M.MAV_MISSION_NO_SPACE
        OUTCOMES["MAV_MISSION_NO_SPACE"] += 1
    assert untouched(flying) >= before


def test_unreachable_from_the_current_position_is_denied_by_the_controller(flying):
    # 990 m north and 290 m up: inside the range and ceiling limits, but the first leg from the
    # vehicle is ~1030 m, more than the controller will fly in one leg (MissionLimits.max_leg_m).
    far = [item(0, M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL_INT, lat=HOME[0], lon=HOME[1], z=HOME[2]),
           item(1, M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_LOCAL_NED, lat=990.0, lon=0.0, z=-290.0),
           item(2, M.MAV_CMD_NAV_LAND, lat=0, lon=0, z=0.0)]
    before = untouched(flying)
    ack = flying.gcs.upload(far)
    assert ack is not None and ack.type == M.MAV_MISSION_DENIED, result_name(ack.type) if ack else "no ack"
    OUTCOMES["MAV_MISSION_DENIED"] += 1
    st = flying.gcs.wait("STATUSTEXT", 3.0, lambda m: "unreachable" in m.text)
    assert st is not None
    assert untouched(flying) >= before


def test_client_vanishing_mid_upload_is_cancelled_running_mission_untouched(flying):
    before = untouched(flying)
    items = running_mission()
    asked = collections.Counter()

    def vanish_after_two(req, n):
        asked[req.seq] += 1
        return [items[req.seq]] if req.seq < 2 else []  # then silence

    ack = flying.gcs.upload(items, on_request=vanish_after_two)
    assert set(asked) == {0, 1, 2} and asked[2] >= 2  # asked again, then gave up
    assert ack is not None and ack.type == M.MAV_MISSION_OPERATION_CANCELLED
    OUTCOMES["MAV_MISSION_OPERATION_CANCELLED"] += 1
    assert untouched(flying) >= before


@pytest.mark.parametrize("fault", ["dropped", "duplicated", "out-of-order"])
def test_recoverable_faults_end_accepted_with_exactly_what_was_sent(flying, fault):
    gcs = flying.gcs
    before = untouched(flying)
    items = running_mission()

    asked = collections.Counter()

    def answer(req, n):
        seq = req.seq
        asked[seq] = n  # times asked for it so far
        if fault == "dropped":
            return [] if seq == 2 and n == 1 else [items[seq]]  # item 2 lost once: the retry brings it
        if fault == "duplicated":
            return [items[seq], items[seq]]
        # out of order: first answer with the next item (and a stale earlier one), then the right one
        if n == 1 and seq + 1 < len(items):
            return [items[seq + 1]] + ([items[seq - 1]] if seq else [])
        return [items[seq]]

    ack = gcs.upload(items, on_request=answer)
    assert ack is not None and ack.type == M.MAV_MISSION_ACCEPTED, result_name(ack.type) if ack else "no ack"
    OUTCOMES[f"{fault}: MAV_MISSION_ACCEPTED"] += 1
    if fault in ("dropped", "out-of-order"):
        assert asked[2] >= 2  # it asked again instead of taking what came
    assert [fields(m) for m in gcs.download()] == flying.reference  # exactly the sent items
    # The same mission again: the controller holds and the test restarts it where it was.
    cmd = gcs.start_mission(max(before, 3))
    assert cmd is not None and cmd.result == M.MAV_RESULT_ACCEPTED
    assert untouched(flying) >= 1
