"""controller/autopilot/modes/orbit.py: join a circle smoothly, circle it at the radius and speed, facing as told."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot_sim import airborne_sim
from controller.math.mrp import to_euler
from controller.model.enums import Command, Mode, Result


def circling(sim, seconds, center):
    out = []
    for _ in range(int(seconds / 0.1)):
        sim.run(0.1)
        x = sim.plant.x
        out.append((math.hypot(x[0] - center[0], x[1] - center[1]), float(np.linalg.norm(x[3:5])),
                    float(to_euler(np.ascontiguousarray(x[6:9]))[2]), math.atan2(center[1] - x[1], center[0] - x[0]),
                    float(x[2])))
    return np.array(out)


@pytest.mark.parametrize("radius", [10.0, -15.0])
def test_orbit_at_the_radius_and_speed_facing_the_centre(radius):
    sim = airborne_sim(5.0)
    center = (20.0, 5.0)
    r = sim.cmd(Command.ORBIT, p1=radius, p2=3.0, p3=0.0, p4=center[0], p5=center[1], p6=-8.0)
    assert r.result == Result.ACCEPTED, r
    assert sim.ap.mode == Mode.ORBIT and sim.ap.active_mode.orbit_radius == radius
    sim.run(sim.ap.active_mode.t_circle - sim.ap.ctx.t + 3.0)  # the join, and a moment to settle
    c = circling(sim, 60.0, center)  # about 3 turns of 10 m at 3 m/s
    assert np.abs(c[:, 0] - abs(radius)).max() < 1.0
    assert np.abs(c[:, 1] / 3.0 - 1.0).max() < 0.10
    face = np.remainder(c[:, 2] - c[:, 3] + np.pi, 2 * np.pi) - np.pi
    assert np.degrees(np.abs(face)).max() < 5.0
    assert np.abs(c[:, 4] + 8.0).max() < 0.2


def test_direction_follows_the_sign_of_the_radius():
    for radius, sign in ((10.0, 1.0), (-10.0, -1.0)):
        sim = airborne_sim(5.0)
        sim.cmd(Command.ORBIT, p1=radius, p2=3.0, p3=0.0, p4=20.0, p5=0.0, p6=math.nan)
        sim.run(sim.ap.active_mode.t_circle - sim.ap.ctx.t + 1.0)
        a = []
        for _ in range(40):
            sim.run(0.1)
            a.append(math.atan2(sim.plant.x[1], sim.plant.x[0] - 20.0))
        assert np.sign(np.unwrap(a)[-1] - np.unwrap(a)[0]) == sign  # > 0: bearing from north to east: clockwise


def test_orbit_defaults_changes_and_bad_values():
    sim = airborne_sim(5.0)
    r = sim.cmd(Command.ORBIT, p1=12.0, p2=math.nan, p3=math.nan, p4=math.nan, p5=math.nan, p6=math.nan)
    assert r.result == Result.ACCEPTED and sim.ap.active_mode.speed == 1.0  # PX4's 1 m/s
    o = sim.ap.active_mode
    assert o.center_ne == pytest.approx(tuple(sim.plant.x[0:2]), abs=0.1) and o.down == pytest.approx(-5.0, abs=0.1)
    sim.run(5.0)
    r = sim.cmd(Command.ORBIT, p1=math.nan, p2=2.0, p3=math.nan, p4=math.nan, p5=math.nan, p6=math.nan)
    assert r.result == Result.ACCEPTED and sim.ap.active_mode is o and o.radius == 12.0 and o.speed == 2.0
    for bad in (dict(p1=0.5), dict(p1=5000.0), dict(p1=10.0, p2=-1.0), dict(p1=10.0, p3=9.0),
                dict(p1=math.inf), dict(p1=10.0, p4=1e6, p5=0.0)):
        kw = dict(p2=math.nan, p3=math.nan, p4=math.nan, p5=math.nan, p6=math.nan) | bad
        assert sim.cmd(Command.ORBIT, **kw).result == Result.INVALID, bad
    assert sim.ap.mode == Mode.ORBIT and o.radius == 12.0  # untouched by the refusals
    fast = sim.cmd(Command.ORBIT, p1=2.0, p2=10.0, p3=math.nan, p4=math.nan, p5=math.nan, p6=math.nan)
    assert fast.result == Result.ACCEPTED and o.speed <= math.sqrt(0.9 * sim.ap.settings.acc_max * 2.0) + 1e-9


def test_an_orbit_a_moment_into_a_takeoff_climbs_to_the_circle_and_never_dives():
    """Recorded by the generated sequences: an orbit 2 s into a takeoff once took the vehicle into the ground."""
    from autopilot_sim import Sim

    sim = Sim()
    sim.run(0.1)
    assert sim.cmd(Command.ARM).result == Result.ACCEPTED
    assert sim.cmd(Command.TAKEOFF, p1=math.nan).result == Result.ACCEPTED
    assert sim.run(10.0, until=lambda s: -s.plant.x[2] > 1.0)  # climbing
    start_alt = -sim.plant.x[2]
    assert sim.cmd(Command.ORBIT, p1=8.0, p2=3.0, p3=5.0, p4=134.5, p5=68.6, p6=-43.0).result == Result.ACCEPTED
    alts, dist = [], []
    sim.run(90.0, until=lambda s: (alts.append(-s.plant.x[2]),
                                   dist.append(math.hypot(s.plant.x[0] - 134.5, s.plant.x[1] - 68.6)), False)[2])
    assert min(alts) > start_alt - 0.1 and max(alts) < 43.5
    assert abs(dist[-1] - 8.0) < 0.5 and sim.ap.mode == Mode.ORBIT  # on the circle, far away, after the approach


def test_an_orbit_from_rest_on_its_circle_gathers_speed_along_it_and_turns_to_the_centre_meanwhile():
    """PX4's orbit from a hold on the circle: accelerates along the circle at once, turning its heading meanwhile
    (no swing back to gather speed, no wait for the heading first)."""
    sim = airborne_sim(5.0)
    center = (0.0, 5.0)  # the vehicle, facing north, is on the circle's west point
    r = sim.cmd(Command.ORBIT, p1=5.0, p2=2.5, p3=0.0, p4=center[0], p5=center[1], p6=math.nan)
    assert r.result == Result.ACCEPTED, r
    c = circling(sim, 8.0, center)
    t = np.arange(1, len(c) + 1) * 0.1  # s after the command
    assert np.abs(c[:, 0] - 5.0).max() < 0.1  # on the circle throughout
    assert np.all(np.abs(c[t >= 2.0, 1] - 2.5) < 0.1)  # at its speed within 2 s
    face = np.degrees(np.abs(np.remainder(c[:, 2] - c[:, 3] + np.pi, 2 * np.pi) - np.pi))
    assert face[t >= 5.0].max() < 2.0  # facing the centre within 5 s (a quarter turn at MPC_YAWRAUTO_MAX)
    assert np.abs(c[:, 4] + 5.0).max() < 0.2  # at its altitude
