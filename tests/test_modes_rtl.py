"""controller/autopilot/modes/rtl.py: PX4's return, to home or the closest rally point, landing and disarming."""

from __future__ import annotations

import math

import numpy as np

from autopilot_sim import airborne
from controller.model.enums import Command, Mode, Result
from controller.params import with_param
from controller.transport.wire import RallyRequest


def fly_out(sim, n, e, alt):
    sim.cmd(Command.REPOSITION, p1=-1.0, p2=math.nan, p3=n, p4=e, p5=-alt, p6=1.0)
    assert sim.run(60.0, until=lambda s: np.linalg.norm(s.plant.x[0:3] - (n, e, -alt)) < 0.2)


def test_return_climbs_flies_home_descends_lands_and_disarms():
    sim = airborne(5.0)
    fly_out(sim, 40.0, 30.0, 10.0)  # 50 m away
    assert sim.cmd(Command.RETURN).result == Result.ACCEPTED
    assert sim.ap.mode == Mode.RTL and sim.ap.active_mode.target_ned == (0.0, 0.0, 0.0)
    top = []
    assert sim.run(300.0, until=lambda s: (top.append(-s.plant.x[2]), s.ap.mode == Mode.DISARMED)[1])
    assert max(top) > 59.5  # RTL_RETURN_ALT 60 m (PX4's default)
    x = sim.plant.x
    assert sim.plant.on_ground and math.hypot(x[0], x[1]) < 1.0
    assert "returning to home" in sim.texts and "touchdown" in sim.texts


def test_return_goes_to_the_closest_rally_point_and_stays_higher_if_already_higher():
    sim = airborne(5.0)
    sim.ap.ctx.settings = with_param(sim.ap.settings, "RTL_RETURN_ALT", 20.0)
    assert sim.ap.handle_rally(RallyRequest(((60.0, 0.0, 0.0), (-200.0, 0.0, 0.0)))).result == Result.ACCEPTED
    fly_out(sim, 45.0, 10.0, 25.0)  # 25 m up: above RTL_RETURN_ALT
    sim.cmd(Command.RETURN)
    assert sim.ap.active_mode.target_ned == (60.0, 0.0, 0.0)
    top = []
    assert sim.run(300.0, until=lambda s: (top.append(-s.plant.x[2]), s.ap.mode == Mode.DISARMED)[1])
    assert max(top) < 25.5  # returned at its own altitude, no climb to 20
    assert np.linalg.norm(sim.plant.x[0:2] - (60.0, 0.0)) < 1.0
    assert "returning to rally point 1" in sim.texts


def test_land_delay_minus_one_hovers_at_the_descent_altitude():
    sim = airborne(5.0)
    s = with_param(with_param(sim.ap.settings, "RTL_LAND_DELAY", -1.0), "RTL_RETURN_ALT", 15.0)
    sim.ap.ctx.settings = with_param(s, "RTL_DESCEND_ALT", 8.0)
    fly_out(sim, 20.0, 0.0, 5.0)
    sim.cmd(Command.RETURN)
    sim.run(120.0)
    assert sim.ap.mode == Mode.RTL and not sim.plant.on_ground
    np.testing.assert_allclose(sim.plant.x[0:3], [0.0, 0.0, -8.0], atol=0.1)


def test_return_on_the_ground_and_bad_rally_points_are_refused():
    sim = airborne(5.0)
    for bad in (((math.nan, 0.0, 0.0),), ((5000.0, 0.0, 0.0),)):
        r = sim.ap.handle_rally(RallyRequest(bad))
        assert r.result == Result.INVALID, r
    assert sim.ap.handle_rally(RallyRequest(((10.0, 0.0, 0.0),))).result == Result.ACCEPTED
    assert sim.ap.handle_rally(RallyRequest(((math.nan, 0.0, 0.0),))).result == Result.INVALID
    assert sim.ap.ctx.rally == ((10.0, 0.0, 0.0),)  # the refused set left the old one
    sim.cmd(Command.LAND)
    sim.run(60.0, until=lambda s: s.ap.mode == Mode.ARMED)
    assert sim.cmd(Command.RETURN).result == Result.ACCEPTED and sim.ap.mode == Mode.ARMED  # landed: stays (PX4)
    assert sim.ap.shown_mode == Mode.RTL
