"""controller.autopilot.modes.mission: items reached as PX4 reaches them (NAV_ACC_RAD, NAV_MC_ALT_RAD)."""

from __future__ import annotations

from autopilot_sim import airborne_sim, reached

from controller.model.enums import Command, ItemKind, Mode, Result
from controller.transport.wire import MissionItem, MissionRequest, ParamOp, ParamRequest

ITEMS = (MissionItem(ItemKind.WAYPOINT, 1, (8.0, 0.0, -5.0)), MissionItem(ItemKind.WAYPOINT, 2, (8.0, 8.0, -5.0)),
         MissionItem(ItemKind.WAYPOINT, 3, (0.0, 8.0, -5.0)))


def test_acceptance_radius_parameters_are_px4s_multicopter_defaults():
    sim = airborne_sim()
    table = dict(sim.ap.handle_param(ParamRequest(ParamOp.LIST)).params)
    assert table["NAV_ACC_RAD"] == 2.0 and table["NAV_MC_ALT_RAD"] == 0.8


def _move(sim, east: float) -> None:
    """Put the plant ``east`` m east of home, all else as it is (the shove of a gust)."""
    x = sim.plant.x
    x[1] = east
    sim.plant.reset(x, sim.plant.t)


def _fly(sim, push_east: float):
    """Start the mission; just before item 1 is reached on the plan, shove the vehicle ``push_east`` m east."""
    assert sim.ap.handle_mission(MissionRequest(1, ITEMS)).result == Result.ACCEPTED
    assert sim.cmd(Command.MISSION_START, p1=0).result == Result.ACCEPTED
    t_item = sim.ap.plan.timeline[0].t_reached
    sim.run(t_item - sim.plant.t - 0.01)
    _move(sim, east=sim.plant.x[1] + push_east)
    t0 = sim.plant.t
    assert sim.run(10.0, until=lambda s: reached(s.texts)[:1] == [1])
    return sim.plant.t - t0, t_item


def test_an_item_is_reached_only_when_the_vehicle_is_within_the_radius():
    sim = airborne_sim()
    late, _ = _fly(sim, 0.0)
    assert late < 0.05  # on the plan's time when the vehicle is there
    sim = airborne_sim()
    late, _ = _fly(sim, 6.0)  # 6 m off: not reached until the law has brought it back within 2 m
    assert late > 0.3
    assert sim.run(60.0, until=lambda s: s.ap.mode == Mode.HOLD)
    assert reached(sim.texts) == [1, 2, 3]


def test_a_vehicle_kept_off_passes_the_item_and_says_how_far():
    sim = airborne_sim()
    assert sim.ap.handle_param(ParamRequest(ParamOp.SET, "NAV_ACC_RAD", 0.05)).result == Result.ACCEPTED
    assert sim.ap.handle_param(ParamRequest(ParamOp.SET, "NAV_MC_ALT_RAD", 0.05)).result == Result.ACCEPTED
    assert sim.ap.handle_mission(MissionRequest(1, ITEMS)).result == Result.ACCEPTED
    assert sim.cmd(Command.MISSION_START, p1=0).result == Result.ACCEPTED
    t_item = sim.ap.plan.timeline[0].t_reached
    sim.run(t_item - sim.plant.t - 0.01)
    for _ in range(600):  # held 3 m off for as long as it takes the plan to reach the next item
        _move(sim, east=sim.ap.reference[1] + 3.0)
        sim.run(0.02)
        if reached(sim.texts):
            break
    assert any(t.startswith("item 1 passed") and "m off" in t for t in sim.texts)
    assert reached(sim.texts)[:1] == [1]  # still reported, in order
