"""controller/autopilot/land_detector.py: every flight that touches down ends idle and disarms, whatever the mode.

Touchdowns in the modes that do not land (a hold caught just above the
ground during a landing, a takeoff cut short, a landing interrupted and
resumed), and PX4's preflight auto-disarm; in none does the vehicle stay
pressed into the ground with thrust on.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot_sim import Sim, airborne_sim
from controller.autopilot.land_detector import LandDetector, LandEvent
from controller.model.enums import Command, Mode, Result


def test_lift_off_then_touchdown_after_the_trigger_time():
    d = LandDetector()
    assert d.landed and d.update(0.0, True, 1.0) is None
    assert d.update(0.1, False, 1.0) is LandEvent.LIFTOFF and not d.landed and d.taken_off
    assert d.update(5.0, True, 1.0) is None and d.maybe_landed
    assert d.update(5.5, False, 1.0) is None  # a bounce starts the count again
    assert d.update(6.0, True, 1.0) is None and d.update(6.9, True, 1.0) is None
    assert d.update(7.0, True, 1.0) is LandEvent.TOUCHDOWN and d.landed
    d.on_arm()
    assert not d.taken_off


def test_contact_while_told_to_climb_with_thrust_is_not_a_touchdown():
    d = LandDetector()
    assert d.update(0.1, False, 1.0) is LandEvent.LIFTOFF  # a hop on arming
    for k in range(30):  # 3 s back on the ground, the climb commanded: PX4 sees no ground contact
        assert d.update(0.2 + 0.1 * k, True, 1.0, climbing=True) is None
    assert not d.landed and not d.maybe_landed
    assert d.update(3.3, True, 1.0) is None and d.update(4.3, True, 1.0) is LandEvent.TOUCHDOWN  # counted from 3.3



def _down_and_idle(sim: Sim, seconds: float = 12.0) -> None:
    """Within ``seconds``: on the ground, disarmed after COM_DISARM_LAND, no thrust from the touchdown on."""
    thrust_after = []

    def watch(s):
        if s.ap.land.landed and s.ap.land.taken_off:
            thrust_after.append(s.ap.thrust)
        return s.ap.mode == Mode.DISARMED

    assert sim.run(seconds, until=watch), (sim.ap.mode, sim.texts[-6:])
    assert sim.plant.on_ground and "touchdown" in sim.texts
    assert thrust_after and max(thrust_after) == 0.0  # idle from the touchdown on: never pressed into the ground


def test_a_hold_caught_just_above_the_ground_touches_down_and_disarms():
    sim = airborne_sim(3.0)
    assert sim.cmd(Command.LAND).result == Result.ACCEPTED
    assert sim.run(30.0, until=lambda s: -s.plant.x[2] < 0.08)
    assert sim.cmd(Command.HOLD).result == Result.ACCEPTED  # brakes from 0.7 m/s down: into the ground
    _down_and_idle(sim)


def test_a_takeoff_cut_short_by_a_hold_low_down_ends_on_the_ground():
    sim = Sim()
    sim.run(0.1)
    assert sim.cmd(Command.ARM).result == Result.ACCEPTED
    assert sim.cmd(Command.TAKEOFF, p1=5.0).result == Result.ACCEPTED
    assert sim.run(10.0, until=lambda s: -s.plant.x[2] > 0.3)
    assert sim.cmd(Command.LAND).result == Result.ACCEPTED
    _down_and_idle(sim, 20.0)


def test_an_interrupted_landing_climbs_away_and_can_land_again():
    sim = airborne_sim(6.0)
    assert sim.cmd(Command.LAND).result == Result.ACCEPTED
    assert sim.run(30.0, until=lambda s: -s.plant.x[2] < 2.0)
    assert sim.cmd(Command.REPOSITION, p1=-1.0, p2=math.nan, p3=math.nan, p4=math.nan, p5=-8.0,
                   p6=1.0).result == Result.ACCEPTED  # change altitude: climbs away
    low = []
    assert sim.run(20.0, until=lambda s: (low.append(-s.plant.x[2]), abs(s.plant.x[2] + 8.0) < 0.05)[1])
    assert min(low) > 1.2  # it stopped the descent, then climbed
    assert sim.cmd(Command.LAND).result == Result.ACCEPTED
    _down_and_idle(sim, 30.0)


def test_armed_without_taking_off_disarms_after_com_disarm_prflt():
    sim = Sim()
    sim.run(0.1)
    assert sim.cmd(Command.ARM).result == Result.ACCEPTED
    assert not sim.run(9.5, until=lambda s: s.ap.mode == Mode.DISARMED)
    assert sim.run(1.0, until=lambda s: s.ap.mode == Mode.DISARMED)
    assert any("no takeoff" in t for t in sim.texts)


def test_a_go_to_from_the_ground_takes_off_vertically_then_flies_there():
    sim = Sim()
    sim.run(0.1)
    assert sim.cmd(Command.ARM).result == Result.ACCEPTED
    assert sim.cmd(Command.REPOSITION, p1=-1.0, p2=math.nan, p3=10.0, p4=0.0, p5=-4.0,
                   p6=1.0).result == Result.ACCEPTED
    path = []
    assert sim.run(40.0, until=lambda s: (path.append(s.plant.x[0:3].copy()),
                                          np.linalg.norm(s.plant.x[0:3] - (10.0, 0.0, -4.0)) < 0.1)[1])
    p = np.array(path)
    assert np.abs(p[-p[:, 2] < 3.5][:, 0]).max() < 0.2  # vertical until near the point's altitude
