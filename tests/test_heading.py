"""Heading tracking: every controller turns to a commanded yaw (the short way) and holds it along a path."""

from __future__ import annotations


import numpy as np
import pytest

from controller.math.mrp import to_euler
from controller.model.state import state_vector
from controller.scenario import load_scenario, make_controller
from controller.trajectory.min_snap import MinSnap, PiecewisePolynomial
from sitl.physics.plant import Plant
from sitl.runtime.inprocess import fly_in_process

SC = load_scenario("paper")
CONTROLLERS = [c.name for c in SC.controllers]
HOVER = (0.0, 0.0, -5.0)


def wrap(a):
    return np.remainder(np.asarray(a) + np.pi, 2 * np.pi) - np.pi


def flown_yaw(log):
    return np.array([to_euler(np.ascontiguousarray(x[6:9]))[2] for x in log.x])


def hover_plant():
    return Plant(SC.vehicle, ground=None, x0=state_vector(pos_ned=HOVER, thrust=SC.vehicle.hover_thrust))


@pytest.mark.parametrize("name", CONTROLLERS)
def test_turns_to_a_yaw_through_180_deg_the_short_way_and_holds_it(name):
    # 0 -> 160 deg, then on through 180 to -150 deg (+50 deg more): always turning left (yaw increasing)
    yaw = np.radians([0.0, 160.0, 210.0])
    first = MinSnap([HOVER, HOVER], 1.0, yaw=yaw[:2], yaw_rate_max=0.8, t0=1.0)
    then = MinSnap([HOVER, HOVER], 1.0, yaw=yaw[1:], yaw_rate_max=0.8, t0=first.duration + 1.0)
    traj = PiecewisePolynomial.concat([first, then])
    log = fly_in_process(hover_plant(), make_controller(SC, name, 1), traj, then.duration + 4.0, SC.control_dt)
    psi = flown_yaw(log)
    err = np.degrees(np.abs(wrap(psi - log.ref[:, 15])))
    settled = log.t >= then.duration + 2.0
    assert err[settled].max() < 2.0, f"{name}: {err[settled].max():.2f} deg off the commanded yaw"
    assert abs(np.degrees(wrap(psi[-1] - np.radians(-150.0)))) < 2.0
    rate = log.x[:, 11]  # body z rate: turning left is positive in FRD
    assert rate.min() > -0.05, f"{name} turned the long way (body rate {rate.min():.2f} rad/s)"
    assert np.abs(log.x[:, 0:3] - HOVER).max() < 0.1  # and stayed where it was


@pytest.mark.parametrize("name", CONTROLLERS)
def test_holds_a_heading_along_a_path(name):
    pts = [HOVER, (8.0, 0.0, -5.0), (8.0, 8.0, -6.0), (0.0, 8.0, -5.0)]
    yaw = np.radians([0.0, 90.0, 90.0, 180.0])
    traj = MinSnap(pts, 2.0, yaw=yaw, acc_max=2.5, yaw_rate_max=0.8, t0=0.5)
    log = fly_in_process(hover_plant(), make_controller(SC, name, 1), traj, traj.duration + 3.0, SC.control_dt)
    err = np.degrees(np.abs(wrap(flown_yaw(log) - log.ref[:, 15])))
    assert err.max() < 2.0, f"{name}: heading {err.max():.2f} deg off along the path"
    pos_err = np.linalg.norm(log.x[:, 0:3] - log.ref[:, 0:3], axis=1)
    assert pos_err.max() < 0.5
