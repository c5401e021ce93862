"""controller/autopilot.py closed loop: the real plant (sitl/plant.py, sitl/ground.py) and WangSu "repaired"."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from controller.autopilot.manager import Autopilot
from controller.trajectory.spiral import Spiral
from controller.laws.wang_su import WangSu
from controller.model.enums import Command, ItemKind, Mode, Result, Severity
from controller.transport.wire import CommandRequest, MissionItem, MissionRequest, ParamOp, ParamRequest, StatusMsg
from sitl.runtime.inprocess import fly
from sitl.physics.plant import Plant

from autopilot_sim import DT, NOMINAL, TRUE, Sim, modes, reached


MISSION = (
    MissionItem(ItemKind.TAKEOFF, 1, (0.0, 0.0, -5.0)),
    MissionItem(ItemKind.WAYPOINT, 2, (4.0, 0.0, -5.0)),
    MissionItem(ItemKind.SPLINE_WAYPOINT, 3, (4.0, 4.0, -6.0)),
    MissionItem(ItemKind.LOITER_TIME, 4, (0.0, 4.0, -5.0), 1.0),
    MissionItem(ItemKind.LAND, 5, (0.0, 4.0, 0.0)),
)


def test_arm_takeoff_fly_a_mission_land_touchdown_disarm():
    sim = Sim()
    ap = sim.ap
    assert ap.handle_param(ParamRequest(ParamOp.SET, "COM_DISARM_LAND", 0.0)).result == Result.ACCEPTED
    sim.run(0.2)
    assert ap.mode == Mode.DISARMED
    assert sim.cmd(Command.ARM).result == Result.ACCEPTED
    sim.run(1.0)
    assert ap.mode == Mode.ARMED and sim.plant.on_ground
    assert sim.plant.x[12] == 0.0  # idle on the ground: no thrust commanded
    assert sim.cmd(Command.TAKEOFF, p1=5.0).result == Result.ACCEPTED
    assert sim.run(30.0, until=lambda s: s.ap.mode == Mode.HOLD)
    assert "takeoff complete" in sim.texts
    sim.run(2.0)
    np.testing.assert_allclose(sim.plant.x[0:3], [0, 0, -5], atol=0.05)

    reply = ap.handle_mission(MissionRequest(42, MISSION, cruise_speed=2.0))
    assert reply.result == Result.ACCEPTED, reply.text
    assert sim.cmd(Command.MISSION_START, p1=0).result == Result.ACCEPTED
    assert ap.mode == Mode.MISSION
    sim.errors.clear()
    assert sim.run(80.0, until=lambda s: "touchdown" in s.texts)
    assert reached(sim.texts) == [1, 2, 3, 4, 5]
    assert sim.texts.index("mission finished") > sim.texts.index("touchdown")
    assert ap.mode == Mode.ARMED and sim.plant.on_ground
    np.testing.assert_allclose(sim.plant.x[0:2], [0.0, 4.0], atol=0.1)
    assert sim.plant.last_touchdown_speed < 0.8
    err = np.array(sim.errors)
    rms = np.sqrt(np.mean(err**2, axis=0))
    print(f"mission tracking RMS n/e/d {rms.round(4)} m, max {np.abs(err).max(axis=0).round(3)} m")
    assert np.all(rms < 0.05) and np.abs(err).max() < 0.2
    st = ap.status(sim.seq, sim.plant.t)
    assert isinstance(st, StatusMsg) and st.mission_id == 42 and st.mission_reached == 4  # an index
    assert StatusMsg.decode(st.encode()).mode == Mode.ARMED

    sim.run(5.0)
    assert ap.mode == Mode.ARMED  # COM_DISARM_LAND = 0: no auto-disarm
    assert sim.cmd(Command.DISARM).result == Result.ACCEPTED
    sim.run(0.1)
    assert ap.mode == Mode.DISARMED and "disarmed" in sim.texts
    assert modes(sim.texts) == ["ARMED", "TAKEOFF", "HOLD", "MISSION", "ARMED", "DISARMED"]


def test_mission_from_the_ground_takes_off_itself_and_auto_disarms():
    sim = Sim()
    sim.run(0.1)
    items = (MissionItem(ItemKind.WAYPOINT, 0, (2.0, 0.0, -3.0)), MissionItem(ItemKind.LAND, 1, (2.0, 0.0, 0.0)))
    assert sim.ap.handle_mission(MissionRequest(1, items)).result == Result.ACCEPTED
    assert sim.cmd(Command.MISSION_START, p1=-1).result == Result.ACCEPTED  # PX4: arms and starts
    assert sim.ap.mode == Mode.MISSION and sim.ap.armed
    assert sim.run(60.0, until=lambda s: s.ap.mode == Mode.DISARMED)
    assert reached(sim.texts) == [0, 1]
    assert "disarmed after landing" in sim.texts
    t_td = sim.texts.index("touchdown")
    assert t_td < sim.texts.index("disarmed after landing")
    np.testing.assert_allclose(sim.plant.x[0:2], [2.0, 0.0], atol=0.1)


def hovering(z=-5.0, vel=(0.0, 0.0, 0.0)):
    x0 = np.zeros(16)
    x0[2] = z
    x0[3:6] = vel
    x0[12] = TRUE.hover_thrust
    return x0


def test_arming_and_disarming_in_the_air_are_refused_unless_forced():
    sim = Sim(x0=hovering(), resume_in_air=False)
    sim.run(0.02)
    assert sim.ap.mode == Mode.DISARMED and not sim.plant.on_ground
    r = sim.cmd(Command.ARM)
    assert r.result == Result.DENIED and "air" in r.text
    assert sim.ap.mode == Mode.DISARMED
    r = sim.cmd(Command.ARM, force=True)
    assert r.result == Result.ACCEPTED and sim.ap.mode == Mode.HOLD
    z_catch = sim.plant.x[2]
    sim.run(6.0)
    assert abs(sim.plant.x[2] - z_catch) < 0.5 and np.linalg.norm(sim.plant.x[3:6]) < 0.05
    assert sim.cmd(Command.DISARM).result == Result.TEMPORARILY_REJECTED  # PX4: "Disarming denied: not landed"
    assert sim.ap.mode == Mode.HOLD
    assert sim.cmd(Command.DISARM, force=True).result == Result.ACCEPTED
    assert sim.ap.mode == Mode.DISARMED
    sim.run(0.1)
    assert sim.plant.x[5] > 0.5  # falling: disarmed means no thrust


def test_a_controller_started_in_flight_holds_where_the_vehicle_is():
    sim = Sim(x0=hovering(-8.0, vel=(1.0, 0.0, 0.0)))
    sim.run(8.0)
    assert sim.ap.mode == Mode.HOLD and sim.ap.armed
    assert any(t.startswith("controller started in flight") for t in sim.texts)
    assert np.linalg.norm(sim.plant.x[3:6]) < 0.05
    assert 0.1 < sim.plant.x[0] < 2.0 and abs(sim.plant.x[2] + 8.0) < 0.3


def test_track_is_bit_identical_to_the_inprocess_run():
    x0 = np.zeros(16)
    x0[0:3] = (2.0, 3.0, 0.0)  # the paper's initial error, free flight
    x0[12] = TRUE.hover_thrust
    traj = Spiral()
    ref_plant = Plant(TRUE, ground=None, x0=x0)
    log = fly(ref_plant, WangSu(NOMINAL, dt=DT), traj, 2.0, DT)
    sim = Sim(ground=None, x0=x0)
    sim.ap.track(traj)
    xs, cmds = [], []
    for _ in range(len(log.t)):
        p = sim.plant
        xs.append(p.x)
        T, tq = sim.ap.step(sim.seq, p.t, p.x, p.on_ground)
        cmds.append(T)
        sim.seq += 1
        p.step(T, tq, 2)
    assert np.array_equal(np.array(xs), log.x)
    assert np.array_equal(np.array(cmds), log.thrust_d)
    assert sim.ap.mode == Mode.TRACK


def test_replacing_the_mission_while_flying_it_holds_and_a_rejected_one_changes_nothing():
    sim = Sim()
    sim.run(0.1)
    sim.cmd(Command.ARM)
    long = tuple(MissionItem(ItemKind.WAYPOINT, i, (3.0 * i, 0.0, -4.0)) for i in range(1, 6))
    assert sim.ap.handle_mission(MissionRequest(1, long)).result == Result.ACCEPTED
    assert sim.cmd(Command.MISSION_START, p1=0).result == Result.ACCEPTED
    sim.run(12.0)
    assert sim.ap.mode == Mode.MISSION
    bad = (MissionItem(ItemKind.WAYPOINT, 0, (math.nan, 0.0, -4.0)),)
    assert sim.ap.handle_mission(MissionRequest(2, bad)).result == Result.INVALID
    too_far = (
        MissionItem(ItemKind.WAYPOINT, 0, (-900.0, 0.0, -4.0)),
        MissionItem(ItemKind.WAYPOINT, 1, (900.0, 0.0, -4.0)),
    )
    assert sim.ap.handle_mission(MissionRequest(3, too_far)).result == Result.INVALID
    assert sim.ap.mode == Mode.MISSION and sim.ap.mission.mission_id == 1
    assert sim.ap.status(0, 0.0).mission_id == 1
    new = (MissionItem(ItemKind.WAYPOINT, 0, (0.0, 0.0, -4.0)),)
    assert sim.ap.handle_mission(MissionRequest(4, new)).result == Result.ACCEPTED
    assert sim.ap.mode == Mode.HOLD and sim.ap.mission.mission_id == 4
    sim.run(8.0)
    assert np.linalg.norm(sim.plant.x[3:6]) < 0.05
    stop = sim.plant.x[0:3]
    assert stop[0] > 3.0  # stopped along the old path, did not fly the new one unasked
    assert sim.cmd(Command.MISSION_START, p1=0).result == Result.ACCEPTED
    assert sim.run(30.0, until=lambda s: "mission finished" in s.texts)
    np.testing.assert_allclose(sim.plant.x[0:3], [0.0, 0.0, -4.0], atol=0.05)


def test_set_mission_current_jumps_ahead():
    sim = Sim()
    sim.run(0.1)
    sim.cmd(Command.ARM)
    # seqs 10..14: commands and status count items by index, events name seqs
    items = tuple(MissionItem(ItemKind.WAYPOINT, 10 + i, (0.0, 2.0 * i, -3.0)) for i in range(5))
    sim.ap.handle_mission(MissionRequest(1, items))
    assert sim.cmd(Command.SET_MISSION_CURRENT, p1=3).result == Result.ACCEPTED
    assert sim.ap.mission_current == 3
    assert sim.cmd(Command.SET_MISSION_CURRENT, p1=5).result == Result.INVALID
    assert sim.cmd(Command.MISSION_START, p1=-1).result == Result.ACCEPTED  # from the current item
    assert sim.run(60.0, until=lambda s: "mission finished" in s.texts)
    assert reached(sim.texts) == [13, 14]
    assert sim.ap.mission_reached == 4 and sim.ap.status(0, 0.0).mission_current == 4
    np.testing.assert_allclose(sim.plant.x[0:3], [0.0, 8.0, -3.0], atol=0.05)


def test_land_and_hold_commands():
    sim = Sim(x0=hovering(-4.0))
    sim.run(0.1)
    assert sim.ap.mode == Mode.HOLD
    assert sim.cmd(Command.HOLD).result == Result.ACCEPTED
    assert sim.cmd(Command.LAND).result == Result.ACCEPTED and sim.ap.mode == Mode.LAND
    assert sim.run(30.0, until=lambda s: s.ap.mode == Mode.ARMED)
    assert sim.plant.on_ground and "touchdown" in sim.texts
    assert sim.cmd(Command.HOLD).result == Result.ACCEPTED and sim.ap.mode == Mode.ARMED  # stays down, in Hold
    assert sim.cmd(Command.MISSION_START).result == Result.DENIED  # no mission
    assert sim.cmd(Command.LAND).result == Result.ACCEPTED and sim.ap.mode == Mode.ARMED  # already down (PX4)


def test_unknown_command_is_unsupported():
    sim = Sim()
    assert sim.ap.handle_command(CommandRequest(99)).result == Result.UNSUPPORTED


def test_non_finite_state_holds_the_last_command_and_says_so():
    sim = Sim(x0=hovering())
    sim.run(0.5)
    ap = sim.ap
    last = ap.step(sim.seq, sim.plant.t, sim.plant.x, False)
    bad = sim.plant.x
    bad[4] = math.nan
    for k in range(3):
        out = ap.step(sim.seq + 1 + k, sim.plant.t + 0.002 * (k + 1), bad, False)
        assert out[0] == last[0] and np.array_equal(out[1], last[1])
    errs = [e for e in ap.drain_events() if e.severity == Severity.ERROR]
    assert len(errs) == 1 and "non-finite" in errs[0].text
    out = ap.step(sim.seq + 5, sim.plant.t + 0.01, sim.plant.x, False)
    assert math.isfinite(out[0])
    assert any(e.text == "state finite again" for e in ap.drain_events())


def test_parameters_list_get_set():
    sim = Sim()
    ap = sim.ap
    names = [n for n, _ in ap.handle_param(ParamRequest(ParamOp.LIST)).params]
    assert "WS_K1" in names and "MPC_XY_CRUISE" in names and "MIS_TAKEOFF_ALT" in names
    assert all(len(n) <= 16 for n in names) and len(set(names)) == len(names)
    r = ap.handle_param(ParamRequest(ParamOp.SET, "MPC_XY_CRUISE", 3.5))
    assert r.result == Result.ACCEPTED and r.params == (("MPC_XY_CRUISE", 3.5),)
    assert ap.settings.cruise_speed == 3.5
    assert ap.handle_param(ParamRequest(ParamOp.GET, "MPC_XY_CRUISE")).params == (("MPC_XY_CRUISE", 3.5),)
    assert ap.handle_param(ParamRequest(ParamOp.SET, "MPC_XY_CRUISE", 99.0)).result == Result.INVALID
    assert ap.handle_param(ParamRequest(ParamOp.SET, "MPC_XY_CRUISE", math.nan)).result == Result.INVALID
    assert ap.settings.cruise_speed == 3.5
    assert ap.handle_param(ParamRequest(ParamOp.GET, "NOPE")).result == Result.UNKNOWN
    assert ap.handle_param(ParamRequest(ParamOp.SET, "NOPE", 1.0)).result == Result.UNKNOWN
    r = ap.handle_param(ParamRequest(ParamOp.SET, "WS_K2", 4.0))
    assert r.result == Result.ACCEPTED and ap.controller.gains.k2 == 4.0
    assert ap.handle_param(ParamRequest(ParamOp.SET, "WS_K2", 1e9)).result == Result.INVALID
    assert ap.controller.gains.k2 == 4.0


def test_takeoff_altitude_parameter_is_the_default():
    sim = Sim()
    sim.ap.handle_param(ParamRequest(ParamOp.SET, "MIS_TAKEOFF_ALT", 2.0))
    sim.run(0.1)
    sim.cmd(Command.ARM)
    assert sim.cmd(Command.TAKEOFF, p1=0.0).result == Result.ACCEPTED
    assert sim.run(30.0, until=lambda s: s.ap.mode == Mode.HOLD)
    sim.run(1.0)
    assert abs(sim.plant.x[2] + 2.0) < 0.05


def test_requests_from_another_thread_while_stepping():
    sim = Sim(x0=hovering())
    errors = []
    stop = threading.Event()

    def client():
        try:
            k = 0
            while not stop.is_set():
                sim.ap.handle_param(ParamRequest(ParamOp.LIST))
                sim.ap.status(k, 0.0).encode()
                sim.ap.handle_command(CommandRequest(Command.HOLD))
                sim.ap.drain_events()
                k += 1
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    th = threading.Thread(target=client)
    th.start()
    try:
        sim.run(1.0)
    finally:
        stop.set()
        th.join(5.0)
    assert not errors and sim.ap.mode == Mode.HOLD
    assert np.linalg.norm(sim.plant.x[3:6]) < 0.5


def test_a_waypoint_split_into_waypoint_and_hold_is_reached_once():
    """The adapter sends NAV_WAYPOINT with a hold time as WAYPOINT + LOITER_TIME sharing one seq."""
    sim = Sim(x0=hovering(-4.0))
    sim.run(0.1)
    items = (
        MissionItem(ItemKind.WAYPOINT, 1, (2.0, 0.0, -4.0)),
        MissionItem(ItemKind.LOITER_TIME, 1, (2.0, 0.0, -4.0), 1.5),
        MissionItem(ItemKind.WAYPOINT, 2, (2.0, 2.0, -4.0)),
    )
    assert sim.ap.handle_mission(MissionRequest(5, items)).result == Result.ACCEPTED
    assert sim.cmd(Command.MISSION_START, p1=0).result == Result.ACCEPTED
    plan = sim.ap.plan
    hold = plan.timeline[1]
    assert hold.t_done - hold.t_reached == pytest.approx(1.5)
    assert sim.run(30.0, until=lambda s: "mission finished" in s.texts)
    assert reached(sim.texts) == [1, 2]
    assert sim.ap.mission_reached == 2  # the index of the last item
    np.testing.assert_allclose(sim.plant.x[0:3], [2.0, 2.0, -4.0], atol=0.05)


def test_set_mission_current_while_flying_replans_from_there():
    sim = Sim(x0=hovering(-3.0))
    sim.run(0.1)
    items = tuple(MissionItem(ItemKind.WAYPOINT, i + 1, (3.0 * (i + 1), 0.0, -3.0)) for i in range(5))
    sim.ap.handle_mission(MissionRequest(1, items))
    sim.cmd(Command.MISSION_START, p1=0)
    assert sim.run(30.0, until=lambda s: reached(s.texts) == [1])
    assert sim.cmd(Command.SET_MISSION_CURRENT, p1=4).result == Result.ACCEPTED
    assert sim.ap.mode == Mode.MISSION and sim.ap.mission_current == 4
    assert sim.run(60.0, until=lambda s: "mission finished" in s.texts)
    assert reached(sim.texts) == [1, 5]
    np.testing.assert_allclose(sim.plant.x[0:3], [15.0, 0.0, -3.0], atol=0.05)


def _fly_mission(prepare_ahead: bool):
    sim = Sim()
    sim.ap.handle_mission(MissionRequest(7, MISSION))
    sim.cmd(Command.ARM)
    sim.cmd(Command.MISSION_START, p1=0)
    out = []
    for _ in range(int(round(40.0 / DT))):
        p = sim.plant
        T, tq = sim.ap.step(sim.seq, p.t, p.x, p.on_ground)
        out.append((T, *np.asarray(tq).tolist()))
        if prepare_ahead:
            sim.ap.prepare(p.t_after(2))  # what the node does once the reply is out
        sim.seq += 1
        p.step(T, tq, 2)
    return out, sim


def test_reference_sampled_ahead_gives_the_same_commands_through_every_mode():
    plain, _ = _fly_mission(False)
    ahead, sim = _fly_mission(True)
    assert plain == ahead  # bit for bit, through takeoff, mission, landing and disarm
    assert sim.ap.mode in (Mode.ARMED, Mode.DISARMED)


def test_step_uses_the_sample_taken_ahead_only_at_its_time():
    x0 = np.zeros(16)
    x0[12] = TRUE.hover_thrust
    traj = Spiral()
    calls = []
    sample = traj.sample
    traj.sample = lambda t: calls.append(t) or sample(t)
    ap = Autopilot(WangSu(NOMINAL, dt=DT), NOMINAL)
    ap.track(traj)
    ap.step(0, 0.0, x0, False)
    ap.prepare(0.002)
    calls.clear()
    ap.step(1, 0.002, x0, False)
    assert calls == []  # sampled ahead
    ap.prepare(0.004)
    ap.step(2, 0.0040000001, x0, False)
    assert calls == [0.004, 0.0040000001]  # announced time missed: sampled afresh
