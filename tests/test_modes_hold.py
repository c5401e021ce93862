"""controller/autopilot/modes/hold.py: hold, and go-to (DO_REPOSITION) from the reference in force."""

from __future__ import annotations

import math

import numpy as np

from autopilot_sim import airborne
from controller.math.mrp import to_euler
from controller.model.enums import Command, Mode, Result


def test_goto_arrives_within_1m_holds_and_faces_the_way_it_flew():
    sim = airborne(5.0)
    r = sim.cmd(Command.REPOSITION, p1=-1.0, p2=math.nan, p3=30.0, p4=-20.0, p5=-12.0, p6=1.0)
    assert r.result == Result.ACCEPTED, r
    assert sim.ap.mode == Mode.HOLD and sim.ap.active_mode.target_ned == (30.0, -20.0, -12.0)
    sim.run(40.0)
    x = sim.plant.x
    assert np.linalg.norm(x[0:3] - (30.0, -20.0, -12.0)) < 1.0
    sim.run(5.0)
    assert np.linalg.norm(sim.plant.x[0:3] - (30.0, -20.0, -12.0)) < 0.1  # and holds there
    heading = math.atan2(-20.0, 30.0)
    assert abs(math.remainder(to_euler(np.ascontiguousarray(x[6:9]))[2] - heading, 2 * math.pi)) < math.radians(2)


def test_a_new_goto_under_way_replans_with_no_step():
    sim = airborne(5.0)
    sim.cmd(Command.REPOSITION, p1=4.0, p2=math.nan, p3=40.0, p4=0.0, p5=-5.0, p6=1.0)
    sim.run(7.0)
    t = sim.ap.ctx.t
    before = sim.ap.plan.trajectory.sample(t)
    assert np.linalg.norm(before[3:6]) > 1.0  # moving
    sim.cmd(Command.REPOSITION, p1=4.0, p2=math.nan, p3=0.0, p4=30.0, p5=-8.0, p6=1.0)
    after = sim.ap.plan.trajectory.sample(t)
    np.testing.assert_allclose(after[:15], before[:15], atol=1e-9)
    sim.run(40.0)
    assert np.linalg.norm(sim.plant.x[0:3] - (0.0, 30.0, -8.0)) < 1.0


def test_pause_and_change_altitude_forms():
    sim = airborne(5.0)
    sim.cmd(Command.REPOSITION, p1=-1.0, p2=math.nan, p3=20.0, p4=0.0, p5=-5.0, p6=1.0)
    sim.run(3.0)
    assert sim.cmd(Command.REPOSITION, p1=-1.0, p2=math.nan, p3=math.nan, p4=math.nan, p5=math.nan,
                   p6=1.0).result == Result.ACCEPTED  # QGroundControl's pause
    sim.run(8.0)
    stop = sim.plant.x[0:3].copy()
    assert 2.0 < stop[0] < 20.0
    sim.cmd(Command.REPOSITION, p1=-1.0, p2=math.nan, p3=math.nan, p4=math.nan, p5=-9.0, p6=1.0)  # change altitude
    sim.run(10.0)
    np.testing.assert_allclose(sim.plant.x[0:3], [stop[0], stop[1], -9.0], atol=0.05)


def test_bad_goto_is_refused_and_the_flight_goes_on():
    sim = airborne(5.0)
    for bad in (dict(p3=math.inf, p4=0.0, p5=-5.0), dict(p3=5000.0, p4=0.0, p5=-5.0), dict(p3=0.0, p4=0.0, p5=5.0)):
        r = sim.cmd(Command.REPOSITION, p1=-1.0, p2=math.nan, p6=1.0, **bad)
        assert r.result == Result.INVALID and r.text.startswith("go-to"), (bad, r)
    assert sim.ap.mode == Mode.HOLD
    assert sim.cmd(Command.REPOSITION, p1=-1.0, p2=math.nan, p3=5.0, p4=0.0, p5=-5.0, p6=0.0).result == Result.ACCEPTED
    sim2 = airborne(5.0)
    sim2.cmd(Command.RETURN)
    r = sim2.cmd(Command.REPOSITION, p1=-1.0, p2=math.nan, p3=5.0, p4=0.0, p5=-5.0, p6=0.0)
    assert r.result == Result.UNSUPPORTED and sim2.ap.mode == Mode.RTL  # no change-mode flag outside hold (PX4)
