"""controller.transport.wire.SensedStateMsg: the state with the period's sensor samples, checked on decode;
the controller's ControlLoop takes it and hands the samples to the estimator."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from controller.estimation.ekf import Ekf
from controller.model import measurements as M
from controller.transport import wire
from controller.transport.node import ControlLoop
from controller.scenario import load_scenario, make_controller, make_trajectory
from controller.autopilot.pilot import TrackPilot
from sitl.physics.plant import Plant
from sitl.physics.world import World
from sitl.sensors.suite import SensorConfig

SC = load_scenario("paper")


@pytest.fixture(scope="module")
def payloads():
    """The first 200 state payloads of the paper scenario with sensors, as the simulator sends them."""
    w = World(Plant.from_scenario(SC), sensors=SensorConfig(), seed=2)
    out = []
    for k in range(200):
        out.append(w.encode_state(k, w.t, w.x, w.on_ground, w.t_after(2)))
        w.step(SC.vehicle.hover_thrust, np.zeros(3), 2)
    return out


def test_round_trip_keeps_every_bit(payloads):
    for p in payloads[:60]:
        msg = wire.SensedStateMsg.decode(p)
        assert isinstance(wire.decode(p), wire.SensedStateMsg)
        assert msg.encode() == p
    m = wire.SensedStateMsg.decode(payloads[50])
    assert m.meas[M.M_N_IMU] == 2 and int(m.meas[M.M_FLAGS]) & M.PRESENT_IMU
    assert len(payloads[50]) == 4 + wire.STATE_BODY.size + 7 + 8 * (14 + 18)  # 424 bytes with 2 IMU samples


def _mutate(p: bytes, offset: int, fmt: str, value) -> bytes:
    return p[:offset] + struct.pack(fmt, value) + p[offset + struct.calcsize(fmt):]


def test_malformed_payloads_are_refused(payloads):
    p = payloads[100]
    base = 4 + wire.STATE_BODY.size
    imu = base + 7
    gps = imu + 8 * 14
    baro = gps + 8 * 11
    bad = {
        "truncated": p[:-8],
        "long": p + b"\0" * 8,
        "too many IMU samples": _mutate(p, base, "<B", 17),
        "count does not match": _mutate(p, base, "<B", 3),
        "flags": _mutate(p, base + 1, "<B", 200),
        "fix type": _mutate(p, base + 2, "<B", 9),
        "nan gyro": _mutate(p, imu + 8, "<d", math.nan),
        "inf accel": _mutate(p, imu + 8 * 6, "<d", math.inf),
        "IMU times out of order": _mutate(p, imu + 8 * 7, "<d", 0.0),
        "IMU sample after the state": _mutate(p, imu, "<d", 99.0),
        "GPS after the state": _mutate(p, gps, "<d", 99.0),
        "negative eph": _mutate(p, gps + 8 * 7, "<d", -1.0),
        "zero pressure": _mutate(p, baro + 8, "<d", 0.0),
        "nan state": _mutate(p, 4 + 16, "<d", math.nan),
        "inf t_next": _mutate(p, base - 8, "<d", math.inf),
    }
    meas = M.empty_measurements()
    for why, b in bad.items():
        with pytest.raises(wire.WireError):
            wire.SensedStateMsg.decode(b)
        before = meas.copy()
        with pytest.raises(wire.WireError):
            wire.decode_sensed_into(b, meas)
        assert np.array_equal(before, meas), why  # a refused payload leaves the block alone


class Pilot(TrackPilot):
    def __init__(self):
        super().__init__(make_controller(SC, "wang_su_repaired", 1), make_trajectory(SC))
        self.seen = []

    def step(self, seq, t, x, on_ground):
        self.seen.append(np.array(x))
        return super().step(seq, t, x, on_ground)


def test_control_loop_flies_the_ekf_on_the_samples_and_refuses_what_it_cannot_use(payloads):
    pilot = Pilot()
    loop = ControlLoop(pilot, estimator=Ekf())
    for p in payloads[:100]:
        assert loop.on_state(p) is not None
    assert loop.on_state(payloads[99]) is not None and loop.duplicates == 1  # a repeat: from the cache
    assert loop.steps == 100 and loop.rejected == 0
    truth = wire.SensedStateMsg.decode(payloads[99]).x
    assert not np.array_equal(pilot.seen[-1], truth)  # the estimate...
    assert np.linalg.norm(pilot.seen[-1][0:3] - truth[0:3]) < 0.1  # ...close to the truth
    # the EKF cannot fly on a plain StateMsg: refused with the reason, never reaches the pilot
    n = len(pilot.seen)
    assert loop.on_state(wire.encode_state(100, 0.2, truth, False)) is None
    assert loop.rejected == 1 and len(pilot.seen) == n
    # a corrupted sensor block is refused like a corrupted state
    bad = _mutate(payloads[100], 4 + wire.STATE_BODY.size + 7 + 8, "<d", math.nan)
    assert loop.on_state(bad) is None and loop.rejected == 2


def test_the_truth_estimator_flies_a_sensed_state_as_the_state(payloads):
    a, b = ControlLoop(Pilot()), ControlLoop(Pilot())
    for k, p in enumerate(payloads[:50]):
        m = wire.SensedStateMsg.decode(p)
        assert a.on_state(p) == b.on_state(wire.encode_state(m.seq, m.t, m.x, m.on_ground, m.t_next))
