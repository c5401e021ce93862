"""controller/autopilot/failsafe.py: geofence, battery and data-link failsafes, closed loop on simulated time."""

from __future__ import annotations

import math


from autopilot_sim import airborne_sim
from controller.model.enums import Command, ItemKind as K, Mode, Result, Severity, StatusFlag
from controller.params import with_param
from controller.transport.wire import BatteryMsg, FenceRequest, GroundLinkMsg, MissionItem, MissionRequest, \
    OffboardSetpointMsg

BOX = FenceRequest(((True, ((-30.0, -30.0), (30.0, -30.0), (30.0, 30.0), (-30.0, 30.0)), 0.0),))


def setting(sim, name, value):
    sim.ap.ctx.settings = with_param(sim.ap.settings, name, value)


def test_an_offboard_flight_out_of_the_fence_returns_with_gf_action_return():
    sim = airborne_sim(5.0)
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
    sim = airborne_sim(5.0)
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
    sim = airborne_sim(5.0)
    sim.ap.handle_fence(BOX)
    for bad in (FenceRequest(((True, ((0.0, 0.0), (1.0, 1.0)), 0.0),)),
                FenceRequest(((True, ((0.0, 0.0), (math.nan, 1.0), (1.0, 0.0)), 0.0),))):
        assert sim.ap.handle_fence(bad).result == Result.INVALID
    assert len(sim.ap.store.fence.zones) == 1 and sim.ap.store.fence.zones[0].vertices[1] == (30.0, -30.0)


def test_battery_low_warns_critical_returns_emergency_lands():
    sim = airborne_sim(5.0)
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
    sim = airborne_sim(5.0)
    sim.ap.handle_setpoint(GroundLinkMsg())
    sim.run(12.0)
    assert sim.ap.mode == Mode.HOLD and not any("data link" in t for t in sim.texts)  # NAV_DLL_ACT 0: off
    setting(sim, "NAV_DLL_ACT", 3.0)
    sim.ap.handle_setpoint(GroundLinkMsg())
    sim.run(10.5)
    assert sim.ap.mode == Mode.LAND and "data link lost for 10 s: land" in sim.texts
    sim.ap.handle_setpoint(GroundLinkMsg())
    assert [e.text for e in sim.ap.drain_events()] == ["data link regained"]


# ---- the estimate: PX4 commander's checks and mode fallback (the failsafe's MODE_NEEDS / FALLBACK_CHAIN) -------
import dataclasses  # noqa: E402

import pytest  # noqa: E402

from controller.autopilot.failsafe import FALLBACK_CHAIN, MODE_NEEDS, TERMINATE, EstimateChecks, fallback  # noqa: E402
from controller.autopilot.settings import FlightSettings  # noqa: E402
from controller.estimation.health import TRUTH  # noqa: E402


def health(**kw):
    return dataclasses.replace(TRUTH, t=0.0, **kw)


NO_XY = dict(xy_valid=False, global_valid=False, since_gnss_pos=5.1)


class Source:
    """A stand-in estimator health the test sets (the failsafe reads whatever ``health()`` returns)."""

    def __init__(self):
        self.h = health()

    def __call__(self):
        return self.h


def test_each_mode_falls_back_as_px4_when_the_estimate_cannot_carry_it():
    s = FlightSettings()
    checks = EstimateChecks()
    met = checks.update(1.0, health(**NO_XY), s, True, 0.0, 0.0, [])
    assert met == {"attitude", "altitude"}
    for mode in (Mode.HOLD, Mode.MISSION, Mode.RTL, Mode.TAKEOFF, Mode.ORBIT, Mode.LAND, Mode.OFFBOARD, Mode.TRACK):
        assert fallback(mode, met, s) == Mode.DESCEND, mode  # return and land need a position too
    assert fallback(Mode.POSITION, met, s) == Mode.ALTITUDE  # COM_POSCTL_NAVL 0
    assert fallback(Mode.POSITION, met, with_param(s, "COM_POSCTL_NAVL", 1.0)) == Mode.DESCEND
    assert fallback(Mode.ALTITUDE, met, s) == Mode.ALTITUDE
    # global position lost, local kept (no accuracy): land, as PX4's Hold -> RTL -> Land
    far = EstimateChecks().update(1.0, health(eph=20.0, global_valid=True), s, True, 0.0, 0.0, [])
    assert "local position" not in far and "global position" not in far
    assert fallback(Mode.HOLD, far, s) == Mode.LAND
    no_att = EstimateChecks().update(1.0, health(attitude_valid=False), s, True, 0.0, 0.0, [])
    assert fallback(Mode.DESCEND, no_att, s) == TERMINATE
    assert FALLBACK_CHAIN == (Mode.RTL, Mode.LAND, Mode.DESCEND)
    assert not any(m in MODE_NEEDS[Mode.DESCEND] for m in ("local position", "global position", "altitude"))


def test_position_accuracy_checks_have_px4s_hysteresis():
    """checkPosVelValidity: invalid beyond 2.5 x COM_POS_FS_EPH while valid; valid again below it after 1 s."""
    s, checks = FlightSettings(), EstimateChecks()
    assert "local position" in checks.update(0.0, health(eph=12.0), s, True, 0.0, 0.0, [])  # < 12.5 m
    assert "local position" not in checks.update(0.1, health(eph=13.0), s, True, 0.0, 0.0, [])
    assert "local position" not in checks.update(0.2, health(eph=6.0), s, True, 0.0, 0.0, [])  # not below 5 m
    assert "local position" not in checks.update(0.3, health(eph=4.0), s, True, 0.0, 0.0, [])  # probation
    assert "local position" in checks.update(1.3, health(eph=4.0), s, True, 0.0, 0.0, [])
    assert "local position" not in EstimateChecks().update(0.0, health(since_imu=1.5), s, True, 0.0, 0.0, [])


def test_the_navigation_test_fails_after_two_seconds_of_both_ratios_over_one():
    s, checks, events = FlightSettings(), EstimateChecks(), []
    bad = health(vel_test_ratio=3.0, pos_test_ratio=2.0)
    checks.update(0.0, health(vel_test_ratio=0.3, pos_test_ratio=0.3), s, True, 0.0, 0.0, events)
    for k in range(1, 21):
        checks.update(0.1 * k, bad, s, True, 0.0, 0.0, events)
    assert not checks.nav_failed
    met = checks.update(2.2, bad, s, True, 0.0, 0.0, events)
    assert checks.nav_failed and "local position" not in met and "global position" not in met
    assert events == [(Severity.EMERGENCY, "Navigation failure! Land and recalibrate sensors")]
    # after 30 s of flight (or 5 m/s) the test has passed and is no longer run (PX4)
    later = EstimateChecks()
    later.update(40.0, health(vel_test_ratio=0.3, pos_test_ratio=0.3), s, True, 0.0, 0.0, [])
    for k in range(50):
        later.update(40.1 + 0.1 * k, bad, s, True, 0.0, 0.0, [])
    assert later.nav_passed and not later.nav_failed


def test_a_hold_that_loses_its_position_descends_lands_and_never_climbs():
    sim = airborne_sim(10.0)
    src = Source()
    sim.ap.bind_estimator(src)
    z_hold = sim.plant.x[2]
    sim.run(1.0)
    assert sim.ap.mode == Mode.HOLD
    assert not sim.ap.status(0, sim.plant.t).flags & StatusFlag.POSITION_INVALID
    src.h = health(**NO_XY)
    sim.run(0.3)
    assert sim.ap.mode == Mode.DESCEND
    flags = sim.ap.status(0, sim.plant.t).flags  # what the ground is told
    assert flags & StatusFlag.POSITION_INVALID and flags & StatusFlag.GLOBAL_POSITION_INVALID
    assert not flags & StatusFlag.ALTITUDE_INVALID
    assert any(t.startswith("failsafe: global position, local position lost (horizontal position not fused "
                            "for 5.1 s): descend") for t in sim.texts)
    r = sim.cmd(Command.HOLD)  # PX4: "Switching to Hold is currently not available"
    assert r.result == Result.TEMPORARILY_REJECTED and "no valid position" in r.text and sim.ap.mode == Mode.DESCEND
    zs = []
    sim.run(5.0, until=lambda s: zs.append(s.plant.x[2]) and False)
    rate = (zs[-1] - zs[-500]) / 1.0  # m/s down over the last second: MPC_LAND_SPEED on the vertical velocity
    assert rate == pytest.approx(sim.ap.settings.land_speed, abs=0.1)
    src.h = health(**NO_XY, z_valid=False, v_z_valid=False)  # blind: PX4's 0.15 m/s^2 downward
    assert sim.run(60.0, until=lambda s: zs.append(s.plant.x[2]) or s.ap.mode == Mode.DISARMED)
    assert min(zs) > z_hold - 0.3  # never above the hold altitude (+ 0.3 m)
    assert "touchdown" in sim.texts and sim.plant.last_touchdown_speed < 2.5


def test_battery_land_on_an_invalid_position_becomes_a_descend():
    sim = airborne_sim(5.0)
    src = Source()
    sim.ap.bind_estimator(src)
    setting(sim, "COM_LOW_BAT_ACT", 2.0)
    src.h = health(xy_valid=False, global_valid=False, since_gnss_pos=6.0)
    sim.ap.handle_battery(BatteryMsg(sim.plant.t, 20.0, 10.0, 0.06, 4000.0, 6))
    sim.run(0.3)
    assert sim.ap.mode == Mode.DESCEND
