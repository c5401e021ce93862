"""controller.transport.node.ControlLoop: the controller side of the lockstep, without transport."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from controller.transport import wire
from controller.autopilot.pilot import TrackPilot
from controller.transport.node import ControlLoop
from controller.scenario import load_scenario, make_controller, make_trajectory
from sitl.physics.factory import build_plant

SC = load_scenario("paper")


class CountingPilot(TrackPilot):
    """The real TrackPilot, counting its calls."""

    def __init__(self):
        super().__init__(make_controller(SC, "wang_su_repaired", 1), make_trajectory(SC))
        self.steps = []
        self.resets = []

    def reset(self, t, x):
        self.resets.append(t)
        super().reset(t, x)

    def step(self, seq, t, x, on_ground):
        self.steps.append(seq)
        return super().step(seq, t, x, on_ground)


def _state(seq, x=None, t=None):
    x0 = SC.initial_state if x is None else x
    return wire.encode_state(seq, seq * SC.control_dt if t is None else t, x0, False)


def test_reply_matches_seq_and_t_and_duplicates_come_from_cache():
    pilot = CountingPilot()
    loop = ControlLoop(pilot)
    r0 = loop.on_state(_state(0))
    cmd = wire.CommandMsg.decode(r0)
    assert cmd.seq == 0 and cmd.t == 0.0 and np.isfinite(cmd.thrust)
    assert loop.on_state(_state(0)) == r0  # the simulator re-sent state 0
    assert pilot.steps == [0] and pilot.resets == [0.0]
    r1 = wire.CommandMsg.decode(loop.on_state(_state(1)))
    assert r1.seq == 1 and r1.t == SC.control_dt
    assert pilot.steps == [0, 1] and loop.duplicates == 1


def test_first_state_and_sequence_jump_reinitialise():
    pilot = CountingPilot()
    loop = ControlLoop(pilot)
    loop.on_state(_state(40))  # a restarted controller joins at step 40
    loop.on_state(_state(41))
    loop.on_state(_state(0))  # the simulator restarted
    assert pilot.resets == [40 * SC.control_dt, 0.0]
    assert loop.resets == 2


@pytest.mark.parametrize("announce", [False, True], ids=["no t_next", "t_next announced"])
def test_commands_equal_direct_controller_calls(announce):
    plant = build_plant(SC)
    ctl = make_controller(SC, "wang_su_repaired", 1)
    traj = make_trajectory(SC)
    ctl.reset(plant.t, plant.x)
    pilot_traj = make_trajectory(SC)
    sampled = []
    sample = pilot_traj.sample
    pilot_traj.sample = lambda t: sampled.append(t) or sample(t)
    loop = ControlLoop(TrackPilot(make_controller(SC, "wang_su_repaired", 1), pilot_traj))
    for k in range(50):
        t, x = float(plant.t), plant.x
        T, tau = ctl.update(t, x, traj.sample(t))
        t_next = float(plant.t_after(2)) if announce else math.nan
        c = wire.CommandMsg.decode(loop.on_state(wire.encode_state(k, t, x, plant.on_ground, t_next)))
        assert (c.thrust, c.torque_body) == (T, tuple(tau))
        sampled.clear()
        loop.prepare()  # the node calls this once the reply is out
        assert sampled == ([t_next] if announce else [])
        plant.step(T, tau, 2)


def test_malformed_and_non_finite_states_never_reach_the_pilot():
    pilot = CountingPilot()
    loop = ControlLoop(pilot)
    good = _state(0)
    bad = [b"", b"VT", good[:-1], good + b"\0", b"XX" + good[2:],
           wire.CommandMsg(0, 0.0, 1.0, (0, 0, 0)).encode()]
    for v in (np.nan, np.inf, -np.inf, 1e308):
        x = SC.initial_state.copy()
        x[5] = v
        if v == 1e308:
            x[6] = 1e308  # finite values whose sum overflows
        bad.append(_state(0, x))
    bad.append(good[:12] + struct.pack("<d", np.nan) + good[20:])  # t = nan
    for b in bad:
        assert loop.on_state(b) is None
    assert pilot.steps == [] and loop.rejected == len(bad)
    assert loop.on_state(good) is not None  # and it still works


class OffsetEstimator:
    """An estimator that believes the vehicle is 1 m further north than it is."""

    name = "offset"

    def __init__(self):
        self.resets = []

    def reset(self, t, x):
        self.resets.append(t)

    def update(self, t, x):
        est = np.array(x)
        est[0] += 1.0
        return est


def test_the_pilot_flies_on_the_estimate_and_the_estimator_restarts_with_it():
    truth_pilot, est_pilot = CountingPilot(), CountingPilot()
    seen = []
    step = est_pilot.step
    est_pilot.step = lambda seq, t, x, g: (seen.append(np.array(x)), step(seq, t, x, g))[1]
    truth, estimated = ControlLoop(truth_pilot), ControlLoop(est_pilot, estimator=OffsetEstimator())
    for k in range(20):
        a = wire.CommandMsg.decode(truth.on_state(_state(k)))
        b = wire.CommandMsg.decode(estimated.on_state(_state(k)))
    assert seen[0][0] == SC.initial_state[0] + 1.0  # the estimate, not the message's state
    assert a.torque_body != b.torque_body  # the law reacts to the 1 m it believes in
    estimated.on_state(_state(27))  # a jump: pilot and estimator start again together
    assert estimated.estimator.resets == [0.0, 27 * SC.control_dt] == est_pilot.resets
