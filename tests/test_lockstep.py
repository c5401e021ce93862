"""The lockstep scheduler (sitl.runtime.lockstep) with a real in-memory peer: the controller loop of
controller.transport.node driving the paper scenario's Wang-Su controller, no transport."""

from __future__ import annotations

import math
import struct
import threading
import time

import numpy as np
import pytest

from controller.transport import wire
from controller.autopilot.pilot import TrackPilot
from controller.transport.node import ControlLoop
from controller.scenario import load_scenario, make_controller, make_trajectory
from controller.model.enums import Severity, SimState
from sitl.runtime.inprocess import fly
from sitl.runtime.lockstep import InMemoryPeer, Lockstep, LockstepConfig, Verdict, parse_command
from sitl.physics.factory import build_plant

SC = load_scenario("paper")
DT = SC.control_dt


def _loop():
    return ControlLoop(TrackPilot(make_controller(SC, "wang_su_repaired", 1), make_trajectory(SC)))


def _rows():
    rows = []

    def rec(seq, t, x, on_ground, thrust, torque):
        rows.append((seq, t, x.copy(), thrust, tuple(torque)))

    return rows, rec


def _clean_run(steps):
    loop = _loop()
    rows, rec = _rows()
    plant = build_plant(SC)
    Lockstep(plant, InMemoryPeer(loop.on_state), LockstepConfig(control_dt=DT), recorder=rec).run(steps=steps)
    return plant, rows


def test_equals_inprocess_fly_bit_for_bit():
    steps = 250
    ref = fly(build_plant(SC), make_controller(SC, "wang_su_repaired", 1), make_trajectory(SC), steps * DT, DT)
    plant, rows = _clean_run(steps)
    assert len(rows) == steps == ref.t.shape[0]
    assert [r[0] for r in rows] == list(range(steps))
    assert np.array_equal(np.array([r[1] for r in rows]), ref.t)
    assert np.array_equal(np.stack([r[2] for r in rows]), ref.x)
    assert np.array_equal(np.array([r[3] for r in rows]), ref.thrust_d)
    assert np.array_equal(np.array([r[4] for r in rows]), ref.torque_d)
    # and the plant ends where fly's plant ends
    p = build_plant(SC)
    fly(p, make_controller(SC, "wang_su_repaired", 1), make_trajectory(SC), steps * DT, DT)
    assert np.array_equal(plant.x, p.x)


def test_bad_commands_are_ignored_and_counted():
    loop = _loop()
    bad_seen = {"n": 0}

    def respond(payload):
        reply = loop.on_state(payload)
        seq = struct.unpack_from("<Q", payload, 4)[0]
        if seq % 7 == 3:
            bad_seen["n"] += 1
            junk = [
                b"garbage",  # too short
                reply[:-1],  # truncated
                b"XX" + reply[2:],  # bad magic
                reply[:4] + struct.pack("<Qd4d", seq, struct.unpack_from("<d", reply, 12)[0], math.nan, 0, 0, 0),
                reply[:4] + struct.pack("<Qd4d", seq, 0.0, math.inf, -math.inf, 0, 0),  # inf - inf
                reply[:4] + struct.pack("<Qd4d", seq, 0.0, 1e308, 1e308, 0, 0),  # overflows
                wire.CommandMsg(seq + 5, 0.0, 1.0, (0.0, 0.0, 0.0)).encode(),  # future
            ]
            if seq > 0:
                junk.append(wire.CommandMsg(seq - 1, 0.0, 1e3, (1.0, 1.0, 1.0)).encode())  # stale
            junk.append(wire.CommandMsg(seq, 123.0, 1e3, (1.0, 1.0, 1.0)).encode())  # right seq, wrong t
            return junk + [reply, reply]  # and a duplicate after the real one
        return reply

    plant = build_plant(SC)
    rows, rec = _rows()
    ls = Lockstep(plant, InMemoryPeer(respond), LockstepConfig(control_dt=DT), recorder=rec)
    assert ls.run(steps=100) == 100
    clean_plant, clean_rows = _clean_run(100)
    assert np.array_equal(plant.x, clean_plant.x)
    assert all(a[3] == b[3] for a, b in zip(rows, clean_rows))
    n = bad_seen["n"]
    assert n == 14
    assert ls.garbage.n == 6 * n
    assert ls.future.n == n
    # stale: seq-1 (all but step 3's first... seq 3 > 0 always), wrong t, plus the duplicate
    assert ls.stale.n == 3 * n
    assert ls.holds == 0


def test_late_reply_holds_plant_and_resumes():
    loop = _loop()
    calls = {"late": 0}

    def respond(payload):
        seq = struct.unpack_from("<Q", payload, 4)[0]
        if seq == 40 and calls["late"] < 3:
            calls["late"] += 1  # the first three publications of state 40 get no answer
            return None
        return loop.on_state(payload)

    events = []
    plant = build_plant(SC)
    cfg = LockstepConfig(control_dt=DT, reply_timeout=0.05, republish_period=0.03)
    ls = Lockstep(plant, InMemoryPeer(respond), cfg, on_event=lambda s, t: events.append((s, t, plant.t)))
    assert ls.run(steps=100) == 100
    late = [e for e in events if "late" in e[1]]
    resumed = [e for e in events if "resuming" in e[1]]
    assert len(late) == 1 and late[0][0] == Severity.WARNING
    assert late[0][2] == pytest.approx(40 * DT)  # simulated time stood still at step 40
    assert len(resumed) == 1 and resumed[0][2] == late[0][2]
    assert ls.holds == 1 and ls.state == SimState.RUNNING
    assert calls["late"] == 3
    clean_plant, _ = _clean_run(100)
    assert np.array_equal(plant.x, clean_plant.x)  # a hold changes nothing


def test_lost_peer_holds_until_it_comes_back():
    loop = _loop()
    peer = None
    back = threading.Event()

    def respond(payload):
        seq = struct.unpack_from("<Q", payload, 4)[0]
        if seq == 30 and not back.is_set():
            peer.present = False  # the controller dies before answering
            threading.Timer(0.2, lambda: (back.set(), setattr(peer, "present", True), peer.wake())).start()
            return None
        return loop.on_state(payload)

    peer = InMemoryPeer(respond)
    events = []
    plant = build_plant(SC)
    cfg = LockstepConfig(control_dt=DT, reply_timeout=0.05, republish_period=1.0)
    ls = Lockstep(plant, peer, cfg, on_event=lambda s, t: events.append((time.perf_counter(), s, t)))
    w0 = time.perf_counter()
    assert ls.run(steps=60) == 60
    lost = [e for e in events if "lost" in e[2]]
    assert len(lost) == 1 and lost[0][1] == Severity.WARNING
    assert lost[0][0] - w0 < 1.0
    assert any("resuming" in e[2] for e in events)
    # the controller came back and was given state 30 at once (not after republish_period)
    assert time.perf_counter() - w0 < 0.9


def test_no_peer_at_start_waits_then_runs():
    loop = _loop()
    peer = InMemoryPeer(loop.on_state)
    peer.present = False
    events = []
    ls = Lockstep(build_plant(SC), peer, LockstepConfig(control_dt=DT, republish_period=0.02),
                  on_event=lambda s, t: events.append(t))
    threading.Timer(0.1, lambda: (setattr(peer, "present", True), peer.wake())).start()
    assert ls.run(steps=10) == 10
    assert events[0].startswith("waiting for a controller")
    assert events[1].startswith("controller connected")
    assert ls.holds == 0


def test_stop_during_hold_returns():
    peer = InMemoryPeer(lambda p: None)  # never answers
    ls = Lockstep(build_plant(SC), peer, LockstepConfig(control_dt=DT, reply_timeout=0.02, republish_period=0.01))
    threading.Timer(0.15, ls.stop).start()
    t0 = time.perf_counter()
    assert ls.run(steps=10) == 0
    assert time.perf_counter() - t0 < 2.0
    assert peer.published >= 3  # state 0 re-sent while waiting
    assert ls.t == SC.t0


class FakeClock:
    """Wall time that advances only when the scheduler sleeps (and a fixed cost per reading)."""

    def __init__(self):
        self.now = 1000.0
        self.slept = []

    def clock(self):
        self.now += 1e-6
        return self.now

    def sleep(self, s):
        self.slept.append(s)
        self.now += s


@pytest.mark.parametrize("speed", [1.0, 4.0, 0.5])
def test_pacing_follows_speed(speed):
    loop = _loop()
    fc = FakeClock()
    ls = Lockstep(build_plant(SC), InMemoryPeer(loop.on_state), LockstepConfig(control_dt=DT, speed=speed),
                  clock=fc.clock, sleep=fc.sleep)
    ls.run(steps=501)
    wall_start = fc.now
    slept_before = sum(fc.slept)
    ls.run(steps=500)
    elapsed = fc.now - wall_start
    assert elapsed == pytest.approx(500 * DT / speed, rel=0.01)
    assert sum(fc.slept) - slept_before > 0.9 * 500 * DT / speed


def test_speed_zero_never_sleeps():
    fc = FakeClock()
    loop = _loop()
    ls = Lockstep(build_plant(SC), InMemoryPeer(loop.on_state), LockstepConfig(control_dt=DT, speed=0.0),
                  clock=fc.clock, sleep=fc.sleep)
    ls.run(steps=200)
    assert fc.slept == []


def test_parse_command():
    ok = wire.CommandMsg(7, 0.014, 40.0, (0.1, -0.2, 0.3)).encode()
    assert parse_command(ok, 7, 0.014) == (Verdict.OK, (40.0, (0.1, -0.2, 0.3)))
    assert parse_command(ok, 8, 0.016)[0] == Verdict.STALE
    assert parse_command(ok, 6, 0.012)[0] == Verdict.FUTURE
    assert parse_command(ok, 7, 0.0)[0] == Verdict.STALE
    for bad in (b"", b"VT", ok[:-1], ok + b"\0", wire.StateMsg(7, 0.0, np.zeros(16)).encode(),
                bytes([ok[0], ok[1], 9]) + ok[3:]):
        v, why = parse_command(bad, 7, 0.014)
        assert v == Verdict.GARBAGE and isinstance(why, str) and why


def test_config_and_plant_checks():
    with pytest.raises(ValueError):
        LockstepConfig(speed=-1.0)
    with pytest.raises(ValueError):
        LockstepConfig(control_dt=0.0)
    with pytest.raises(ValueError):
        Lockstep(build_plant(SC), InMemoryPeer(lambda p: None), LockstepConfig(control_dt=0.0015))


def test_each_state_announces_the_exact_time_of_the_next():
    states = []
    loop = _loop()

    def respond(payload):
        states.append(wire.StateMsg.decode(payload))
        return loop.on_state(payload)

    Lockstep(build_plant(SC), InMemoryPeer(respond), LockstepConfig(control_dt=DT)).run(steps=300)
    assert len(states) == 300
    # bit-equal, not close: the controller samples its reference at t_next ahead of time
    assert all(a.t_next == b.t for a, b in zip(states, states[1:]))
    assert all(s.t_next > s.t for s in states)


# ----------------------------------------------------------------------
# The gate: the clock stands still at a limit and runs on when allowed
# ----------------------------------------------------------------------
def _gated(limit_steps):
    loop = _loop()
    rows, rec = _rows()
    plant = build_plant(SC)
    ls = Lockstep(plant, InMemoryPeer(loop.on_state), LockstepConfig(control_dt=DT), recorder=rec)
    return ls, rows


def test_gate_stands_still_and_a_run_with_pauses_equals_one_without():
    steps = 200
    _, clean = _clean_run(steps)
    ls, rows = _gated(0)
    stood: list[tuple[int, float]] = []
    ls.on_pause = lambda seq, t, payload: stood.append((seq, t))
    ls.pause()
    done = threading.Event()
    worker = threading.Thread(target=lambda: (ls.run(steps=steps), done.set()), daemon=True)
    worker.start()
    for chunk in (0, 1, 37, 62):  # 0: standing stays standing
        deadline = time.monotonic() + 10
        target = ls.allow(chunk) if chunk else ls.seq
        while not (ls.paused and ls.seq == target) and not done.is_set():
            assert time.monotonic() < deadline, "the gate did not close"
            time.sleep(0.001)
        assert ls.paused and len(rows) == target  # standing at `target`: nothing integrated past it
        assert ls.t == pytest.approx(target * DT, abs=1e-12)
    ls.free()
    worker.join(10)
    assert done.is_set()
    assert [s for s, _ in stood] == [0, 1, 38, 100]  # on_pause once per standstill, at its step
    assert len(rows) == steps
    for a, b in zip(rows, clean):  # bit for bit, pauses or not
        assert a[0] == b[0] and a[1] == b[1] and np.array_equal(a[2], b[2]) and a[3] == b[3] and a[4] == b[4]


def test_stop_wakes_a_standing_clock():
    ls, rows = _gated(0)
    ls.pause()
    result = {}
    worker = threading.Thread(target=lambda: result.setdefault("done", ls.run(steps=10)), daemon=True)
    worker.start()
    deadline = time.monotonic() + 10
    while not ls.paused:
        assert time.monotonic() < deadline
        time.sleep(0.001)
    ls.stop()
    worker.join(5)
    assert not worker.is_alive() and result["done"] == 0 and rows == []


def test_run_to_a_step_twice_runs_once():
    ls, rows = _gated(0)
    ls.pause()
    worker = threading.Thread(target=lambda: ls.run(steps=100), daemon=True)
    worker.start()
    for _ in range(2):  # the same absolute request again (an answer that was lost): nothing more is integrated
        assert ls.allow_to(40) == 40
        deadline = time.monotonic() + 10
        while not (ls.paused and ls.seq == 40):
            assert time.monotonic() < deadline
            time.sleep(0.001)
    assert len(rows) == 40 and ls.allow_to(10) == 40  # never back: at least the step at the gate
    ls.stop()
    worker.join(5)
