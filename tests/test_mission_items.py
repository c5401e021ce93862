"""Mission items a PX4 plan may hold, flown closed loop: headings, loiters, delay, jumps, return, payload items."""

from __future__ import annotations

import math

import numpy as np

from autopilot_sim import Sim, reached
from controller.math.mrp import to_euler
from controller.model.enums import Command, ItemKind as K, Mode, Result
from controller.transport.wire import MissionItem, MissionRequest


def fly_items(items, seconds, until=None, **kw):
    sim = Sim(**kw)
    sim.run(0.1)
    assert sim.ap.handle_mission(MissionRequest(1, tuple(items))).result == Result.ACCEPTED
    assert sim.cmd(Command.ARM).result == Result.ACCEPTED
    assert sim.cmd(Command.MISSION_START, p1=0.0).result == Result.ACCEPTED
    sim.run(seconds, until=until)
    return sim


def yaw_of(sim):
    return float(to_euler(np.ascontiguousarray(sim.plant.x[6:9]))[2])


def test_without_item_yaws_the_vehicle_faces_along_the_path():
    items = [MissionItem(K.TAKEOFF, 1, (0, 0, -5)), MissionItem(K.WAYPOINT, 2, (20, 0, -5), 2.0),
             MissionItem(K.WAYPOINT, 3, (20, 20, -5), 2.0), MissionItem(K.WAYPOINT, 4, (0, 20, -5), 2.0)]
    headings = {}
    sim = Sim()
    sim.run(0.1)
    sim.ap.handle_mission(MissionRequest(1, tuple(items)))
    sim.cmd(Command.ARM)
    sim.cmd(Command.MISSION_START, p1=0.0)

    def watch(s):
        for seq in reached(s.texts):
            headings.setdefault(seq, yaw_of(s))
        return s.ap.mode == Mode.HOLD

    assert sim.run(120.0, until=watch)
    # each stop faces the leg that arrived there (east of north: 0, 90, 180 deg)
    for seq, want in ((2, 0.0), (3, 90.0), (4, 180.0)):
        assert abs(math.degrees(math.remainder(headings[seq] - math.radians(want), 2 * math.pi))) < 3.0, seq


def test_loiter_unlimited_holds_until_the_current_item_moves_on():
    items = [MissionItem(K.TAKEOFF, 1, (0, 0, -5)), MissionItem(K.LOITER_UNLIM, 2, (10, 0, -5)),
             MissionItem(K.WAYPOINT, 3, (10, 10, -5))]
    sim = fly_items(items, 60.0)
    assert sim.ap.mode == Mode.MISSION and np.linalg.norm(sim.plant.x[0:3] - (10, 0, -5)) < 0.05
    assert sim.cmd(Command.SET_MISSION_CURRENT, p1=2.0).result == Result.ACCEPTED
    sim.run(40.0)
    assert sim.ap.mode == Mode.HOLD and np.linalg.norm(sim.plant.x[0:3] - (10, 10, -5)) < 0.05


def test_loiter_turns_circles_the_point_then_goes_on():
    items = [MissionItem(K.TAKEOFF, 1, (0, 0, -5)), MissionItem(K.LOITER_TURNS, 2, (15, 0, -5), 2.0, param2=5.0),
             MissionItem(K.WAYPOINT, 3, (0, 0, -5))]
    rad, arc = [], []
    sim = Sim()
    sim.run(0.1)
    sim.ap.handle_mission(MissionRequest(1, tuple(items)))
    sim.cmd(Command.ARM)
    sim.cmd(Command.MISSION_START, p1=0.0)

    def watch(s):
        x = s.plant.x
        if reached(s.texts)[-1:] == [1] or (2 not in reached(s.texts) and 1 in reached(s.texts)):
            rad.append(math.hypot(x[0] - 15, x[1]))
            arc.append(math.atan2(x[1], x[0] - 15))
        return s.ap.mode == Mode.HOLD

    assert sim.run(200.0, until=watch)
    on = [r for r in rad if abs(r - 5.0) < 1.0]
    assert len(on) > 0.5 * len(rad)  # most of the loiter on the 5 m circle
    assert abs(np.unwrap(arc)[-1] - np.unwrap(arc)[0]) > 2 * 2 * math.pi * 0.9  # two turns
    assert reached(sim.texts) == [1, 2, 3] and np.linalg.norm(sim.plant.x[0:3] - (0, 0, -5)) < 0.05


def test_delay_jump_payload_items_and_return_at_the_end():
    items = [MissionItem(K.TAKEOFF, 1, (0, 0, -5)), MissionItem(K.WAYPOINT, 2, (10, 0, -5)),
             MissionItem(K.IGNORED, 3), MissionItem(K.WAYPOINT, 4, (10, 10, -5)), MissionItem(K.DELAY, 5, param=3.0),
             MissionItem(K.JUMP, 6, param=1.0, param2=2.0), MissionItem(K.RETURN, 7)]
    sim = fly_items(items, 400.0, until=lambda s: s.ap.mode == Mode.DISARMED)
    r = reached(sim.texts)
    assert r.count(2) == 2 and r.count(4) == 2 and r.count(5) == 2  # the jump flew 2..6 once more
    assert "mode RTL: mission item" in sim.texts
    assert sim.plant.on_ground and math.hypot(*sim.plant.x[0:2]) < 1.0  # landed at home


def test_jump_and_loiter_turns_checks():
    base = [MissionItem(K.TAKEOFF, 1, (0, 0, -5)), MissionItem(K.WAYPOINT, 2, (10, 0, -5))]
    sim = Sim()
    sim.run(0.1)
    for bad in (MissionItem(K.JUMP, 3, param=1.0, param2=9.0), MissionItem(K.JUMP, 3, param=0.5, param2=2.0),
                MissionItem(K.LOITER_TURNS, 3, (10, 0, -5), 1.0, param2=0.5),
                MissionItem(K.LAND, 3), ):
        items = base + [bad] + ([MissionItem(K.WAYPOINT, 4, (0, 0, -5))] if bad.kind == K.LAND else [])
        assert sim.ap.handle_mission(MissionRequest(1, tuple(items))).result == Result.INVALID, bad
    assert sim.ap.mission is None  # nothing replaced
