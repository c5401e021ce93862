"""link.mission: the one item type (bit-identical on the wire), the MAVLink numbers of the capability, checks, limits,
the kinds a PX4 plan holds, fence and rally items, the three plan types and the store.

In-process: pymavlink packs and parses; the capability table is
controller.autopilot.mission.capability's. The same rules over real UDP are
in tests/test_link_mission_protocol.py.
"""

from __future__ import annotations

import dataclasses
import math
import random

import pytest
from pymavlink.dialects.v20 import all as M

from controller.autopilot.mission.capability import CAPABILITY, POSITION_FRAMES, Frame
from controller.model.enums import ItemKind
from controller.transport import wire
from link.geodesy import DEFAULT_HOME, Home
from link.mission.checks import check_fence_item, check_item, check_rally_item
from link.mission.convert import fence_to_wire, rally_to_wire, to_wire
from link.mission.item import GLOBAL_FRAMES, LOCAL_FRAMES, Item
from link.mission.mapping import COMMAND_OF_KIND, FRAME_OF, IGNORED_COMMANDS, KIND_OF_COMMAND, NAV_COMMANDS
from link.mission.plans import PLAN_TYPES, ignored_summary
from link.mission.store import StoredPlan, load_plans, save_plans

HOME = Home(*DEFAULT_HOME)
REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT
NAN = math.nan


def packed(msg) -> bytes:
    return msg.pack(M.MAVLink(None, 255, 190))


def parsed(buf: bytes):
    return M.MAVLink(None).parse_char(bytearray(buf))


# ------------------------------------------------------------------ the item on the wire
def test_degE7_round_trips_exactly_through_float64_degrees():
    rng = random.Random(58)
    edges = [0, 1, -1, 900_000_000, -900_000_000, 1_800_000_000, -1_800_000_000, 2**31 - 1, -(2**31)]
    for x in edges + [rng.randint(-(2**31), 2**31 - 1) for _ in range(200_000)]:
        assert round(x / 1e7 * 1e7) == x, x


@pytest.mark.parametrize("frame", [M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_FRAME_GLOBAL,
                                   M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_MISSION, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT])
def test_mission_item_int_comes_back_bit_identical(frame):
    rng = random.Random(frame)
    for seq in range(300):
        sent = M.MAVLink_mission_item_int_message(
            1, 1, seq, frame, rng.choice(list(KIND_OF_COMMAND) + [M.MAV_CMD_DO_JUMP]), rng.randint(0, 1),
            rng.randint(0, 3), *(rng.choice([NAN, 0.0, rng.uniform(-1e4, 1e4)]) for _ in range(4)),
            rng.randint(-(2**31), 2**31 - 1), rng.randint(-(2**31), 2**31 - 1),
            rng.choice([NAN, rng.uniform(-1e3, 1e3)]), 0)
        wire_bytes = packed(sent)
        item = Item.from_message(parsed(wire_bytes))
        assert packed(item.to_int(seq)) == wire_bytes


@pytest.mark.parametrize("frame", [REL, M.MAV_FRAME_GLOBAL, M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_MISSION])
def test_legacy_mission_item_comes_back_bit_identical(frame):
    rng = random.Random(frame + 100)
    for seq in range(300):
        sent = M.MAVLink_mission_item_message(
            1, 1, seq, frame, rng.choice(list(KIND_OF_COMMAND)), 0, 1,
            *(rng.choice([NAN, 0.0, rng.uniform(-1e4, 1e4)]) for _ in range(4)),
            rng.choice([NAN, 0.0, rng.uniform(-90, 90), 1e-9]), rng.choice([NAN, rng.uniform(-180, 180)]),
            rng.choice([NAN, rng.uniform(-1e3, 1e3)]), 0)
        wire_bytes = packed(sent)
        item = Item.from_message(parsed(wire_bytes))
        assert packed(item.to_float(seq)) == wire_bytes


def test_x_and_y_travel_by_frame():
    assert Item(M.MAV_CMD_NAV_WAYPOINT, REL, lat=47.5, lon=-8.25).xy_int() == (475_000_000, -82_500_000)
    assert Item(M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_LOCAL_NED, lat=3.5, lon=-2.25).xy_int() == (35_000, -22_500)
    assert Item(M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_FRAME_MISSION, lat=7.0, lon=2.0).xy_int() == (7, 2)
    assert Item(M.MAV_CMD_NAV_LAND, REL, lat=NAN, lon=NAN).xy_int() == (0, 0)  # NaN ("here") travels as 0
    assert Item(M.MAV_CMD_NAV_WAYPOINT, REL, lat=1e30, lon=-1e30).xy_int() == (2**31 - 1, -(2**31))
    assert {M.MAV_FRAME_GLOBAL_INT, REL} <= GLOBAL_FRAMES and M.MAV_FRAME_LOCAL_NED in LOCAL_FRAMES


# ------------------------------------------------------------------ the capability in MAVLink numbers
def test_every_kind_the_vehicle_flies_has_a_mav_cmd_and_every_frame_a_mav_frame():
    assert set(COMMAND_OF_KIND) == set(CAPABILITY.items)
    assert {KIND_OF_COMMAND[c] for c in COMMAND_OF_KIND.values()} == set(CAPABILITY.items)
    frames = set().union(*(spec.frames for spec in CAPABILITY.items.values()))
    assert frames <= set(FRAME_OF.values())
    assert {KIND_OF_COMMAND[c] for c in NAV_COMMANDS} == {k for k, spec in CAPABILITY.items.items() if spec.positional}
    assert set(POSITION_FRAMES) | {Frame.NONE} == set(FRAME_OF.values())


@pytest.mark.parametrize("item, result, text", [
    (Item(M.MAV_CMD_DO_SET_SERVO, M.MAV_FRAME_MISSION), M.MAV_MISSION_UNSUPPORTED, "not a command this vehicle flies"),
    (Item(M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, REL, (5, 0, 0, 0), 1, 1, 0), M.MAV_MISSION_UNSUPPORTED, "not a command"),
    (Item(M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_MISSION), M.MAV_MISSION_UNSUPPORTED_FRAME, "is not supported"),
    (Item(M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT, lat=1, lon=1, alt=5),
     M.MAV_MISSION_UNSUPPORTED_FRAME, "MAV_FRAME_GLOBAL_TERRAIN_ALT"),
    (Item(M.MAV_CMD_NAV_LOITER_TIME, REL, (3600.5, 0, 0, 0), 1, 1, 5), M.MAV_MISSION_INVALID_PARAM1, "loiter time"),
    (Item(M.MAV_CMD_NAV_WAYPOINT, REL, (-1, 0, 0, 500), 1, 1, 5), M.MAV_MISSION_INVALID_PARAM1, "hold time"),  # first
    (Item(M.MAV_CMD_NAV_TAKEOFF, REL, (0, 0, 0, 361), 1, 1, 5), M.MAV_MISSION_INVALID_PARAM4, "yaw"),
    (Item(M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_FRAME_MISSION, (0.5, 2, 0, 0)), M.MAV_MISSION_INVALID_PARAM1, "speed type"),
    (Item(M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_FRAME_MISSION, (1, 15.01, 0, 0)), M.MAV_MISSION_INVALID_PARAM2, "15"),
    (Item(M.MAV_CMD_NAV_WAYPOINT, REL, (0, 0, 0, NAN), NAN, NAN, 5), M.MAV_MISSION_INVALID_PARAM5_X, "latitude"),
    (Item(M.MAV_CMD_NAV_LAND, REL, (0, 0, 0, NAN), 1, NAN, 0), M.MAV_MISSION_INVALID_PARAM6_Y, "longitude"),
    (Item(M.MAV_CMD_NAV_WAYPOINT, REL, lat=90.5, lon=1, alt=5), M.MAV_MISSION_INVALID_PARAM5_X, "latitude"),
    (Item(M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_LOCAL_NED, lat=1, lon=math.inf, alt=-5),
     M.MAV_MISSION_INVALID_PARAM6_Y, "y"),
    (Item(M.MAV_CMD_NAV_WAYPOINT, REL, lat=1, lon=1, alt=NAN), M.MAV_MISSION_INVALID_PARAM7, "altitude"),
    (Item(M.MAV_CMD_NAV_LAND, REL, lat=1, lon=1, alt=math.inf), M.MAV_MISSION_INVALID_PARAM7, "altitude"),
])
def test_check_item_names_the_first_bad_field_with_its_result(item, result, text):
    verdict = check_item(item)
    assert verdict.result == result and text in verdict.text, verdict


@pytest.mark.parametrize("item", [
    Item(M.MAV_CMD_NAV_TAKEOFF, REL, (0, 0, 0, NAN), NAN, NAN, 5),  # "here"
    Item(M.MAV_CMD_NAV_LAND, REL, (0, 0, 0, NAN), NAN, NAN, NAN),  # here, to the ground
    Item(M.MAV_CMD_NAV_LOITER_TIME, M.MAV_FRAME_GLOBAL_INT, (3600, 0, 0, 0), 47, 8, 500),
    Item(M.MAV_CMD_NAV_SPLINE_WAYPOINT, M.MAV_FRAME_LOCAL_NED, (0, 0, 0, 1e9), 1, 2, -3),  # param4 unused
    Item(M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_FRAME_MISSION, (1, 15, -1, 0)),
    Item(M.MAV_CMD_DO_CHANGE_SPEED, REL, (0, -2, 0, 0), NAN, NAN, NAN),  # no position to check
])
def test_check_item_accepts_what_the_table_allows(item):
    assert check_item(item).accepted


# ------------------------------------------------------------------ range and ceiling
def _at(north: float, east: float, alt: float = 10.0) -> Item:
    lat, lon, _ = HOME.to_geodetic(north, east, 0.0)
    return Item(M.MAV_CMD_NAV_WAYPOINT, REL, (0, 0, 0, NAN), lat, lon, alt)


@pytest.mark.parametrize("item, result", [
    (_at(990.0, 0.0), M.MAV_MISSION_ACCEPTED),
    (_at(0.0, -990.0), M.MAV_MISSION_ACCEPTED),
    (_at(1010.0, 0.0), M.MAV_MISSION_INVALID_PARAM5_X),
    (_at(0.0, 1010.0), M.MAV_MISSION_INVALID_PARAM6_Y),
    (_at(750.0, 700.0), M.MAV_MISSION_INVALID_PARAM5_X),  # 1026 m from home: the distance counts, not the axes
    (_at(10.0, 0.0, 300.0), M.MAV_MISSION_ACCEPTED),
    (_at(10.0, 0.0, 300.5), M.MAV_MISSION_INVALID_PARAM7),
    (_at(10.0, 0.0, -1.0), M.MAV_MISSION_INVALID_PARAM7),  # below home
])
def test_range_and_ceiling_are_the_capability_tables(item, result):
    limits = CAPABILITY.limits
    assert (limits.max_range_m, limits.max_altitude_m) == (1000.0, 300.0)
    conv = to_wire([item], HOME, 0.0, (0.0, 0.0))
    assert conv.result == result, conv.text


def test_wire_items_from_a_mission():
    items = [
        Item(M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL_INT, lat=HOME.lat, lon=HOME.lon, alt=HOME.alt),  # home
        Item(M.MAV_CMD_NAV_TAKEOFF, REL, (0, 0, 0, 90), 0, 0, 5),
        Item(M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_FRAME_MISSION, (1, -1, 0, 0)),  # no change: dropped
        Item(M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_FRAME_MISSION, (1, -2, 0, 0)),  # back to the default: 3 m/s
        Item(M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_LOCAL_NED, (2, 0, 0, NAN), 5, 6, -7),
        Item(M.MAV_CMD_NAV_LAND, REL, (0, 0, 0, NAN), NAN, NAN, NAN),
    ]
    conv = to_wire(items, HOME, 3.0, (1.0, 2.0))
    assert conv.result == M.MAV_MISSION_ACCEPTED and conv.cruise_speed == 3.0
    assert [(w.kind, w.seq) for w in conv.items] == [
        (ItemKind.TAKEOFF, 1), (ItemKind.CHANGE_SPEED, 3), (ItemKind.WAYPOINT, 4), (ItemKind.LOITER_TIME, 4),
        (ItemKind.LAND, 5)]
    takeoff, speed, wp, hold, land = conv.items
    assert takeoff.pos_ned == (1.0, 2.0, -5.0) and takeoff.has_yaw and takeoff.yaw == pytest.approx(math.pi / 2)
    assert speed.param == 3.0 and wp.pos_ned == (5.0, 6.0, -7.0) and hold.param == 2.0
    assert land.pos_ned == (5.0, 6.0, 0.0) and not land.has_yaw


# ------------------------------------------------------------------ the store
def test_the_store_gives_back_every_plan_exactly(tmp_path):
    items = (Item(M.MAV_CMD_NAV_TAKEOFF, REL, (0.0, 0.0, 0.0, NAN), NAN, NAN, 5.0, 1, 1),
             Item(M.MAV_CMD_NAV_WAYPOINT, REL, (1.5, 0.0, 0.0, 0.0), 47.3978421, 8.5455941, 7.25, 0, 0))
    mission = StoredPlan(items, wire.MissionRequest(12345, (wire.MissionItem(ItemKind.TAKEOFF, 0, (0.0, 0.0, -5.0)),),
                                                    cruise_speed=1.5), 12345)
    fence = StoredPlan((Item(M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, M.MAV_FRAME_GLOBAL, (50.0, 0, 0, 0), 47.39, 8.54),),
                       wire.FenceRequest(((True, ((1.0, 2.0),), 50.0),)), 7)
    plans = {M.MAV_MISSION_TYPE_MISSION: mission, M.MAV_MISSION_TYPE_FENCE: fence,
             M.MAV_MISSION_TYPE_RALLY: StoredPlan()}
    save_plans(tmp_path / "m.json", plans)
    back = load_plans(tmp_path / "m.json")
    assert back.keys() == plans.keys() and back[M.MAV_MISSION_TYPE_RALLY] == StoredPlan()
    assert back[0].plan_id == 12345 and back[0].wire_items == mission.wire_items and back[0].request == mission.request
    assert back[1].request.encode() == fence.request.encode() and back[1].items == fence.items
    assert [packed(i.to_int(s)) for s, i in enumerate(back[0].items)] == [packed(i.to_int(s)) for s, i in
                                                                         enumerate(items)]
    (tmp_path / "old.json").write_text('{"mission_id": 1, "items": [], "wire_items": []}')  # format 1: nothing
    (tmp_path / "bad.json").write_text('{"format": 2, "plans": {"0": {"id": 1, "items": [], "request": "5654"}}}')
    for name in ("old.json", "bad.json", "none.json"):
        assert load_plans(tmp_path / name) is None, name


# ------------------------------------------------------------------ the kinds a PX4 plan may hold
def test_every_new_kind_becomes_its_controller_item():
    at = _at(20.0, 10.0, 8.0)
    items = [
        Item(M.MAV_CMD_NAV_VTOL_TAKEOFF, REL, (0, 0, 0, NAN), 0, 0, 6),  # flown as NAV_TAKEOFF
        Item(M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_FRAME_MISSION, (0, 4.0, -1, 0)),  # airspeed: the speed, for us
        Item(M.MAV_CMD_NAV_LOITER_TURNS, REL, (2, 0, -7.5, 0), at.lat, at.lon, 8.0),  # CCW, radius 7.5 m
        Item(M.MAV_CMD_DO_SET_CAM_TRIGG_DIST, M.MAV_FRAME_MISSION, (25, 0, 1, 0)),
        Item(M.MAV_CMD_NAV_DELAY, M.MAV_FRAME_MISSION, (3.5, -1, -1, -1)),
        Item(M.MAV_CMD_DO_JUMP, M.MAV_FRAME_MISSION, (2, 1, 0, 0)),
        Item(M.MAV_CMD_NAV_LOITER_UNLIM, REL, (0, 0, 0, 45), NAN, NAN, 9),
        Item(M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_FRAME_MISSION),
    ]
    assert all(check_item(i).accepted for i in items)
    conv = to_wire(items, HOME, 0.0, (0.0, 0.0))
    assert conv.result == M.MAV_MISSION_ACCEPTED, conv.text
    kinds = [w.kind for w in conv.items]
    assert kinds == [ItemKind.TAKEOFF, ItemKind.CHANGE_SPEED, ItemKind.LOITER_TURNS, ItemKind.IGNORED, ItemKind.DELAY,
                     ItemKind.JUMP, ItemKind.LOITER_UNLIM, ItemKind.RETURN]
    takeoff, speed, turns, ignored, delay, jump, unlim, ret = conv.items
    assert takeoff.pos_ned == (0.0, 0.0, -6.0) and speed.param == 4.0
    assert turns.param == 2.0 and turns.param2 == -7.5 and turns.pos_ned == pytest.approx((20.0, 10.0, -8.0), abs=1e-6)
    assert ignored.pos_ned[:2] == turns.pos_ned[:2] and delay.param == 3.5
    assert (jump.param, jump.param2) == (1.0, 2.0)  # one repeat, to seq 2
    assert unlim.pos_ned == pytest.approx((20.0, 10.0, -9.0), abs=1e-6) and unlim.yaw == pytest.approx(math.pi / 4)
    assert ret.kind == ItemKind.RETURN and conv.request.items == tuple(conv.items) and conv.plan_id != 0
    assert to_wire([Item(M.MAV_CMD_NAV_VTOL_LAND, REL, (0, 0, 0, NAN), NAN, NAN, NAN)], HOME, 0,
                   (1.0, 2.0)).items[0].kind == ItemKind.LAND


def test_a_jump_to_an_item_not_flown_goes_to_the_next_one_and_out_of_the_mission_is_refused():
    home_entry = Item(M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL, lat=HOME.lat, lon=HOME.lon, alt=HOME.alt)
    items = [home_entry, Item(M.MAV_CMD_NAV_TAKEOFF, REL, (0, 0, 0, NAN), 0, 0, 5), _at(5, 0),
             Item(M.MAV_CMD_DO_JUMP, M.MAV_FRAME_MISSION, (0, 3, 0, 0))]
    conv = to_wire(items, HOME, 0.0, (0.0, 0.0))
    assert conv.items[-1].param2 == 1.0  # seq 0 is home, not flown: the takeoff
    far = items[:3] + [Item(M.MAV_CMD_DO_JUMP, M.MAV_FRAME_MISSION, (7, 3, 0, 0))]
    conv = to_wire(far, HOME, 0.0, (0.0, 0.0))
    assert conv.result == M.MAV_MISSION_INVALID_PARAM1 and "to item 7" in conv.text


@pytest.mark.parametrize("item, result, text", [
    (Item(M.MAV_CMD_NAV_DELAY, M.MAV_FRAME_MISSION, (-1, 14, 30, 0)), M.MAV_MISSION_INVALID_PARAM1, "time-of-day"),
    (Item(M.MAV_CMD_NAV_DELAY, M.MAV_FRAME_MISSION, (3601, 0, 0, 0)), M.MAV_MISSION_INVALID_PARAM1, "delay in"),
    (Item(M.MAV_CMD_NAV_LOITER_TURNS, REL, (1, 0, 0.5, 0), 1, 1, 5), M.MAV_MISSION_INVALID_PARAM3, "|radius| >= 1"),
    (Item(M.MAV_CMD_DO_JUMP, M.MAV_FRAME_MISSION, (1, 101, 0, 0)), M.MAV_MISSION_INVALID_PARAM2, "repeat"),
    (Item(M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_FRAME_MISSION, (3, 2, 0, 0)), M.MAV_MISSION_INVALID_PARAM1, "speed type"),
    (Item(M.MAV_CMD_DO_MOUNT_CONTROL, M.MAV_FRAME_GLOBAL_TERRAIN_ALT), M.MAV_MISSION_UNSUPPORTED_FRAME, "TERRAIN"),
])
def test_the_new_kinds_are_refused_out_of_their_ranges(item, result, text):
    verdict = check_item(item)
    assert verdict.result == result and text in verdict.text, verdict


def test_payload_items_are_accepted_in_any_of_their_frames_and_summed_up_once():
    cam = [Item(c, M.MAV_FRAME_MISSION, (NAN, 1e9, -5, 0), NAN, NAN, NAN) for c in IGNORED_COMMANDS]
    roi = Item(M.MAV_CMD_DO_SET_ROI_LOCATION, REL, (0, 0, 0, 0), 47.4, 8.5, 20)
    assert all(check_item(i).accepted for i in cam + [roi])
    summary = ignored_summary([_at(1, 1)] + cam[:2] + [cam[0], roi])
    assert summary == "4 payload items ignored: DO_SET_CAM_TRIGG_DIST x2, DO_SET_CAM_TRIGG_INTERVAL, DO_SET_ROI_LOCATION"
    assert ignored_summary([_at(1, 1)]) is None


# ------------------------------------------------------------------ fence and rally items
def _vertex(north, east, count=4, cmd=M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, frame=M.MAV_FRAME_GLOBAL):
    lat, lon, _ = HOME.to_geodetic(north, east, 0.0)
    return Item(cmd, frame, (count, 0, 0, 0), lat, lon, 0.0, 0)


SQUARE = [_vertex(-50, -50), _vertex(-50, 50), _vertex(50, 50), _vertex(50, -50)]


@pytest.mark.parametrize("before, item, result, text", [
    ([], Item(M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL, lat=1, lon=1), M.MAV_MISSION_UNSUPPORTED, "not a fence item"),
    ([], _vertex(0, 0, frame=M.MAV_FRAME_LOCAL_NED), M.MAV_MISSION_UNSUPPORTED_FRAME, "fence items are global"),
    ([], _vertex(0, 0, frame=M.MAV_FRAME_MISSION), M.MAV_MISSION_UNSUPPORTED_FRAME, "global"),
    ([], dataclasses.replace(_vertex(0, 0), lat=NAN), M.MAV_MISSION_INVALID_PARAM5_X, "latitude nan"),
    ([], dataclasses.replace(_vertex(0, 0), lon=math.inf), M.MAV_MISSION_INVALID_PARAM6_Y, "longitude inf"),
    ([], _vertex(0, 0, count=2), M.MAV_MISSION_ERROR, "3 or more vertices, not 2"),
    ([], _vertex(0, 0, count=NAN), M.MAV_MISSION_ERROR, "not 0"),
    (SQUARE[:2], _vertex(0, 0, count=5), M.MAV_MISSION_ERROR, "5-vertex polygon inside a 4-vertex"),
    (SQUARE[:2], _vertex(0, 0, cmd=M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION), M.MAV_MISSION_ERROR, "inside a"),
    (SQUARE[:3], Item(M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, M.MAV_FRAME_GLOBAL, (5, 0, 0, 0), 47.39, 8.54),
     M.MAV_MISSION_ERROR, "after 3 of the 4 vertices"),
    ([], Item(M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, M.MAV_FRAME_GLOBAL, (0, 0, 0, 0), 47.39, 8.54),
     M.MAV_MISSION_INVALID_PARAM1, "not a radius"),
    ([], Item(M.MAV_CMD_NAV_FENCE_RETURN_POINT, REL, lat=47.39, lon=8.54, alt=NAN), M.MAV_MISSION_INVALID_PARAM7,
     "altitude"),
    ([Item(M.MAV_CMD_NAV_FENCE_RETURN_POINT, REL, lat=47.39, lon=8.54, alt=10)],
     Item(M.MAV_CMD_NAV_FENCE_RETURN_POINT, REL, lat=47.39, lon=8.54, alt=10), M.MAV_MISSION_ERROR, "one return point"),
])
def test_a_fence_item_is_judged_with_the_items_before_it(before, item, result, text):
    verdict = check_fence_item(item, before)
    assert verdict.result == result and text in verdict.text, verdict


def test_a_fence_becomes_zones_in_ned_about_home():
    circle = Item(M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, M.MAV_FRAME_GLOBAL_INT, (12.5, 0, 0, 0),
                  *HOME.to_geodetic(30.0, -20.0, 0.0)[:2], 0.0)
    ret = Item(M.MAV_CMD_NAV_FENCE_RETURN_POINT, REL, (0, 0, 0, 0), *HOME.to_geodetic(-10.0, 5.0, 0.0)[:2], 15.0)
    triangle = [_vertex(200, 0, 3, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION),
                _vertex(210, 0, 3, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION),
                _vertex(205, 10, 3, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)]
    fence = SQUARE + triangle + [circle, ret]
    assert all(check_fence_item(it, fence[:k]).accepted for k, it in enumerate(fence))
    conv = fence_to_wire(fence, HOME)
    assert conv.result == M.MAV_MISSION_ACCEPTED and conv.plan_id != 0
    req = conv.request
    assert [(z[0], len(z[1]), z[2]) for z in req.zones] == [(True, 4, 0.0), (False, 3, 0.0), (False, 1, 12.5)]
    assert req.zones[0][1][1] == pytest.approx((-50.0, 50.0), abs=1e-6)
    assert req.zones[2][1][0] == pytest.approx((30.0, -20.0), abs=1e-6)
    assert req.return_ned == pytest.approx((-10.0, 5.0, -15.0), abs=1e-6)
    assert wire.FenceRequest.decode(req.encode()) == req
    assert fence_to_wire(SQUARE[:3], HOME).result == M.MAV_MISSION_ERROR  # the last polygon is not closed
    assert fence_to_wire([_vertex(1200, 0, 3), _vertex(1210, 0, 3), _vertex(1205, 10, 3)],
                         HOME).result == M.MAV_MISSION_INVALID_PARAM5_X  # 1.2 km: beyond the range
    empty = fence_to_wire([], HOME)
    assert empty.request == wire.FenceRequest() and empty.plan_id == 0


def test_rally_points_are_checked_and_become_ned_points():
    lat, lon, _ = HOME.to_geodetic(40.0, -30.0, 0.0)
    good = [Item(M.MAV_CMD_NAV_RALLY_POINT, REL, (0, 0, 0, 0), lat, lon, 12.0, 0),
            Item(M.MAV_CMD_NAV_RALLY_POINT, M.MAV_FRAME_GLOBAL, (0, 0, 0, 0), lat, lon, HOME.alt + 20.0, 0)]
    assert all(check_rally_item(i).accepted for i in good)
    req = rally_to_wire(good, HOME).request
    assert req.points[0] == pytest.approx((40.0, -30.0, -12.0), abs=1e-6)
    assert req.points[1][2] == pytest.approx(-20.0, abs=1e-6)
    for bad, result in ((Item(M.MAV_CMD_NAV_WAYPOINT, REL, lat=lat, lon=lon, alt=5), M.MAV_MISSION_UNSUPPORTED),
                        (Item(M.MAV_CMD_NAV_RALLY_POINT, M.MAV_FRAME_LOCAL_NED, lat=1, lon=1, alt=-5),
                         M.MAV_MISSION_UNSUPPORTED_FRAME),
                        (Item(M.MAV_CMD_NAV_RALLY_POINT, REL, lat=NAN, lon=lon, alt=5), M.MAV_MISSION_INVALID_PARAM5_X),
                        (Item(M.MAV_CMD_NAV_RALLY_POINT, REL, lat=lat, lon=lon, alt=NAN), M.MAV_MISSION_INVALID_PARAM7)):
        assert check_rally_item(bad).result == result, bad
    high = [Item(M.MAV_CMD_NAV_RALLY_POINT, REL, (0, 0, 0, 0), lat, lon, 301.0)]
    assert rally_to_wire(high, HOME).result == M.MAV_MISSION_INVALID_PARAM7


def test_one_plan_type_per_mission_type():
    assert set(PLAN_TYPES) == {M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY}
    assert PLAN_TYPES[M.MAV_MISSION_TYPE_FENCE].max_count == wire.MAX_FENCE_VERTICES
    assert PLAN_TYPES[M.MAV_MISSION_TYPE_RALLY].max_count == wire.MAX_RALLY_POINTS
    assert PLAN_TYPES[M.MAV_MISSION_TYPE_MISSION].max_count == CAPABILITY.limits.max_items
    assert isinstance(PLAN_TYPES[M.MAV_MISSION_TYPE_FENCE].cleared(), wire.FenceRequest)
    assert PLAN_TYPES[M.MAV_MISSION_TYPE_RALLY].check(SQUARE[0], ()).result == M.MAV_MISSION_UNSUPPORTED
