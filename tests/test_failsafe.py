"""controller/autopilot/failsafe.py: geofence, battery and data-link failsafes, closed loop on simulated time."""

from __future__ import annotations

import math


from autopilot_sim import airborne
from controller.model.enums import Command, ItemKind as K, Mode, Result
from controller.params import with_param
from controller.transport.wire import BatteryMsg, FenceRequest, GroundLinkMsg, MissionItem, MissionRequest, \
    OffboardSetpointMsg

BOX = FenceRequest(((True, ((-30.0, -30.0), (30.0, -30.0), (30.0, 30.0), (-30.0, 30.0)), 0.0),))


def setting(sim, name, value):
    sim.ap.ctx.settings = with_param(sim.ap.settings, name, value)


def test_an_offboard_flight_out_of_the_fence_returns_with_gf_action_return():
    sim = airborne(5.0)
    setting(sim, "GF_ACTION", 3.0)
    assert sim.ap.handle_fence(BOX).result == Result.ACCEPTED
    sim.ap.handle_setpoint(OffboardSetpointMsg(vel_ned=(0.0, 0.0, 0.0)))
    assert sim.cmd(Command.SET_MODE, p1=float(Mode.OFFBOARD)).result == Result.ACCEPTED
    for _ in range(400):  # fly east at 4 m/s until something happens
        sim.ap.handle_setpoint(OffboardSetpointMsg(vel_ned=(0.0, 4.0, 0.0)))
        sim.run(0.05)
        if sim.ap.mode != Mode.OFFBOARD:
            break
    assert sim.ap.mode == Mode.RTL and 30.0 < sim.plant.x[1] < 34.0
    assert any(t.startswith("geofence breached (outside the inclusion zones): rtl") for t in sim.texts)
    assert sim.run(300.0, until=lambda s: s.ap.mode == Mode.DISARMED)
    assert math.hypot(*sim.plant.x[0:2]) < 1.0


def test_a_goto_or_a_mission_that_would_leave_is_refused_up_front():
    sim = airborne(5.0)
    sim.ap.handle_fence(BOX)
    r = sim.cmd(Command.REPOSITION, p1=-1.0, p2=math.nan, p3=50.0, p4=0.0, p5=-5.0, p6=1.0)
    assert r.result == Result.DENIED and "geofence" in r.text and sim.ap.mode == Mode.HOLD
    out = MissionRequest(3, (MissionItem(K.WAYPOINT, 1, (10.0, 0.0, -5.0)), MissionItem(K.WAYPOINT, 2, (45.0, 0.0, -5.0))))
    r = sim.ap.handle_mission(out)
    assert r.result == Result.DENIED and "seq 2" in r.text and sim.ap.mission is None
    ok = MissionRequest(4, (MissionItem(K.WAYPOINT, 1, (10.0, 0.0, -5.0)),))
    assert sim.ap.handle_mission(ok).result == Result.ACCEPTED
    tight = FenceRequest(((True, ((-30.0, -30.0), (5.0, -30.0), (5.0, 30.0), (-30.0, 30.0)), 0.0),))
    sim.ap.handle_fence(tight)  # now the held mission's first leg crosses the fence
    r = sim.cmd(Command.MISSION_START, p1=0.0)
    assert r.result == Result.DENIED and sim.ap.mode == Mode.HOLD


def test_a_bad_fence_is_refused_and_the_old_one_stays():
    sim = airborne(5.0)
    sim.ap.handle_fence(BOX)
    for bad in (FenceRequest(((True, ((0.0, 0.0), (1.0, 1.0)), 0.0),)),
                FenceRequest(((True, ((0.0, 0.0), (math.nan, 1.0), (1.0, 0.0)), 0.0),))):
        assert sim.ap.handle_fence(bad).result == Result.INVALID
    assert len(sim.ap.store.fence.zones) == 1 and sim.ap.store.fence.zones[0].vertices[1] == (30.0, -30.0)


def test_battery_low_warns_critical_returns_emergency_lands():
    sim = airborne(5.0)
    setting(sim, "COM_LOW_BAT_ACT", 3.0)
    sim.cmd(Command.REPOSITION, p1=-1.0, p2=math.nan, p3=20.0, p4=0.0, p5=-5.0, p6=1.0)
    sim.run(15.0)
    for remaining, mode in ((0.5, Mode.HOLD), (0.14, Mode.HOLD), (0.06, Mode.RTL), (0.04, Mode.LAND)):
        sim.ap.handle_battery(BatteryMsg(sim.plant.t, 22.0, 20.0, remaining, 0.0, 6.0))
        sim.run(0.3)
        assert sim.ap.mode == mode, (remaining, sim.ap.mode)
    said = [t for t in sim.texts if t.startswith("battery")]
    assert said == ["battery low: 14 % remaining", "battery critical: 6 % remaining: rtl",
                    "battery emergency: 4 % remaining: land"]


def test_data_link_loss_acts_only_when_nav_dll_act_is_set_and_says_when_it_is_back():
    sim = airborne(5.0)
    sim.ap.handle_setpoint(GroundLinkMsg())
    sim.run(12.0)
    assert sim.ap.mode == Mode.HOLD and not any("data link" in t for t in sim.texts)  # NAV_DLL_ACT 0: off
    setting(sim, "NAV_DLL_ACT", 3.0)
    sim.ap.handle_setpoint(GroundLinkMsg())
    sim.run(10.5)
    assert sim.ap.mode == Mode.LAND and "data link lost for 10 s: land" in sim.texts
    sim.ap.handle_setpoint(GroundLinkMsg())
    assert [e.text for e in sim.ap.drain_events()] == ["data link regained"]
