"""link.mission: the one item type (bit-identical on the wire), the MAVLink numbers of the capability, checks, limits.

In-process: pymavlink packs and parses; the capability table is
controller.autopilot.mission.capability's. The same rules over real UDP are
in tests/test_link_mission_protocol.py.
"""

from __future__ import annotations

import math
import random

import pytest
from pymavlink.dialects.v20 import all as M

from controller.autopilot.mission.capability import CAPABILITY, POSITION_FRAMES, Frame
from controller.model.enums import ItemKind
from controller.transport import wire
from link.geodesy import DEFAULT_HOME, Home
from link.mission.checks import check_item
from link.mission.convert import to_wire
from link.mission.item import GLOBAL_FRAMES, LOCAL_FRAMES, Item
from link.mission.mapping import COMMAND_OF_KIND, FRAME_OF, KIND_OF_COMMAND, NAV_COMMANDS
from link.mission.store import StoredMission, load_mission, save_mission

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
    assert {KIND_OF_COMMAND[c] for c in NAV_COMMANDS} == set(CAPABILITY.items) - {ItemKind.CHANGE_SPEED}
    assert set(POSITION_FRAMES) | {Frame.NONE} == set(FRAME_OF.values())


@pytest.mark.parametrize("item, result, text", [
    (Item(M.MAV_CMD_DO_JUMP, M.MAV_FRAME_MISSION), M.MAV_MISSION_UNSUPPORTED, "not a command this vehicle flies"),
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
def test_the_store_gives_back_the_mission_exactly(tmp_path):
    items = (Item(M.MAV_CMD_NAV_TAKEOFF, REL, (0.0, 0.0, 0.0, NAN), NAN, NAN, 5.0, 1, 1),
             Item(M.MAV_CMD_NAV_WAYPOINT, REL, (1.5, 0.0, 0.0, 0.0), 47.3978421, 8.5455941, 7.25, 0, 0))
    mission = StoredMission(items, (wire.MissionItem(ItemKind.TAKEOFF, 0, (0.0, 0.0, -5.0)),), 12345)
    save_mission(tmp_path / "m.json", mission)
    back = load_mission(tmp_path / "m.json")
    assert back.mission_id == 12345 and back.wire_items == mission.wire_items
    assert [packed(i.to_int(s)) for s, i in enumerate(back.items)] == [packed(i.to_int(s)) for s, i in enumerate(items)]
    (tmp_path / "bad.json").write_text('{"items": [{"command": 16}]}')
    assert load_mission(tmp_path / "bad.json") is None and load_mission(tmp_path / "none.json") is None
