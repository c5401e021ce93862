"""controller/autopilot/modes/offboard.py: streamed position, velocity and acceleration setpoints, and their loss."""

from __future__ import annotations

import math

import numpy as np

from autopilot_sim import airborne
from controller.model.enums import Command, Mode, Result
from controller.transport.wire import OffboardSetpointMsg

NAN3 = (math.nan, math.nan, math.nan)


def stream(sim, make, seconds, every=0.05):
    """Send ``make(t)`` every ``every`` s of simulated time for ``seconds``; returns (t, position) samples."""
    out = []
    for _ in range(int(round(seconds / every))):
        t = sim.ap.ctx.t
        sim.ap.handle_setpoint(make(t))
        sim.run(every)
        out.append((t, sim.plant.x[0:3].copy()))
    return out


def offboard(sim, first):
    sim.ap.handle_setpoint(first)
    r = sim.cmd(Command.SET_MODE, p1=float(Mode.OFFBOARD))
    assert r.result == Result.ACCEPTED, r


def test_switch_needs_a_stream_and_a_5m_step_has_no_overshoot():
    sim = airborne(5.0)
    assert sim.cmd(Command.SET_MODE, p1=float(Mode.OFFBOARD)).result == Result.TEMPORARILY_REJECTED
    here = tuple(sim.plant.x[0:3])
    offboard(sim, OffboardSetpointMsg(here))
    target = (here[0] + 5.0, here[1], here[2])
    north = [p[0] for _, p in stream(sim, lambda t: OffboardSetpointMsg(target), 15.0)]
    assert max(north) - here[0] <= 5.0 * 1.05
    assert abs(north[-1] - target[0]) < 0.3
    stream(sim, lambda t: OffboardSetpointMsg((target[0], target[1] + 10.0, target[2])), 15.0)
    assert np.linalg.norm(sim.plant.x[0:3] - (target[0], target[1] + 10.0, target[2])) < 0.3


def test_velocity_acceleration_and_mixed_axes():
    sim = airborne(5.0)
    offboard(sim, OffboardSetpointMsg(vel_ned=(0.0, 0.0, 0.0)))
    stream(sim, lambda t: OffboardSetpointMsg(vel_ned=(2.0, -1.0, 0.0)), 6.0)
    np.testing.assert_allclose(sim.plant.x[3:6], (2.0, -1.0, 0.0), atol=0.1)
    z = sim.plant.x[2]
    stream(sim, lambda t: OffboardSetpointMsg(pos_ned=(math.nan, math.nan, z - 3.0), vel_ned=(0.0, 1.0, math.nan)), 8.0)
    assert abs(sim.plant.x[2] - (z - 3.0)) < 0.2 and abs(sim.plant.x[4] - 1.0) < 0.1  # climbed 3 m, moving east
    stream(sim, lambda t: OffboardSetpointMsg(pos_ned=(math.nan, math.nan, z - 3.0), acc_ned=(0.5, 0.0, math.nan),
                                              vel_ned=(math.nan, 0.0, math.nan)), 3.0)
    assert sim.plant.x[3] > 1.0  # accelerating north


def test_a_streamed_circle_of_5m_at_20hz_is_tracked_within_0_2m():
    sim = airborne(5.0)
    c = sim.plant.x[0:3].copy()
    r, w = 5.0, 0.4  # 2 m/s

    def at(t):
        return (c[0] + r * math.cos(w * t) - r, c[1] + r * math.sin(w * t), c[2])

    offboard(sim, OffboardSetpointMsg(at(0.0)))
    t0 = sim.ap.ctx.t
    samples = stream(sim, lambda t: OffboardSetpointMsg(at(t - t0)), 40.0)
    err = [np.linalg.norm(p - at(t - t0 + 0.05)) for t, p in samples[200:]]  # the last 30 s, against the setpoint
    assert np.sqrt(np.mean(np.square(err))) < 0.2


def test_losing_the_stream_holds_after_com_of_loss_t():
    sim = airborne(5.0)
    here = tuple(sim.plant.x[0:3])
    offboard(sim, OffboardSetpointMsg(here))
    stream(sim, lambda t: OffboardSetpointMsg(here), 2.0)
    sim.run(1.0 + 0.2)
    assert sim.ap.mode == Mode.HOLD
    assert any(t.startswith("offboard setpoints lost") for t in sim.texts)


def test_attitude_setpoints_go_straight_into_the_rotational_loop():
    from controller.math import mrp
    from controller.transport.wire import AttitudeSetpointMsg

    sim = airborne(10.0)
    here = tuple(sim.plant.x[0:3])
    offboard(sim, OffboardSetpointMsg(here))
    roll = math.radians(10.0)
    sigma = tuple(mrp.from_dcm(np.array([[1, 0, 0], [0, math.cos(roll), -math.sin(roll)],
                                         [0, math.sin(roll), math.cos(roll)]], dtype=float)))
    hover = sim.ap.settings.hover_thrust * 4.0 * 9.81 / (0.9 * 4.0 * 9.81)  # normalised thrust holding the true weight
    stream(sim, lambda t: AttitudeSetpointMsg(sigma, (0.0, 0.0, 0.0), hover / math.cos(roll)), 2.0)
    euler = mrp.to_euler(np.ascontiguousarray(sim.plant.x[6:9]))
    assert abs(math.degrees(euler[0]) - 10.0) < 1.0 and abs(euler[1]) < math.radians(1.0)
    assert sim.plant.x[4] > 0.5  # rolled right: accelerating east
    yaw0 = mrp.to_euler(np.ascontiguousarray(sim.plant.x[6:9]))[2]
    stream(sim, lambda t: AttitudeSetpointMsg(rates_body=(0.0, 0.0, 0.5), thrust=hover), 2.0)  # rates only
    turned = math.remainder(mrp.to_euler(np.ascontiguousarray(sim.plant.x[6:9]))[2] - yaw0, 2 * math.pi)
    assert 0.7 < turned < 1.1
    back = tuple(sim.plant.x[0:3])
    stream(sim, lambda t: OffboardSetpointMsg(back), 10.0)  # back to a position: flown from where it is
    assert np.linalg.norm(sim.plant.x[3:6]) < 0.2 and np.all(np.isfinite(sim.plant.x))
