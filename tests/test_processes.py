"""Simulator and controller as real processes in lockstep over real zenoh (sitl.runtime.node, controller.transport.node).

Every test picks free ports, binds 127.0.0.1 only and kills its children in ``finally``.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from controller.transport import wire
from controller.model.enums import Result, SimState
from controller.transport.keys import Keys
from controller.transport.access import ZenohAuth, default_credential_path, ensure_credential
from controller.transport.bus import BusConfig, Topology, open_session, wait_matching
from controller.scenario import load_scenario, make_controller, make_trajectory
from sitl.runtime.inprocess import fly
from sitl.physics.factory import build_plant
from sitl.runtime.recorder import RECORD_HEADER, write_flightlog_csv

ROOT = Path(__file__).resolve().parents[1]
SC = load_scenario("paper")
PILOT = "autopilot"  # what `python -m controller` runs by default: Autopilot in Mode.TRACK


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


class Proc:
    """A child process whose stderr lines are collected with their wall-clock arrival time."""

    def __init__(self, args):
        self.args = args
        self.p = subprocess.Popen([sys.executable, *args], env=_env(), cwd=str(ROOT),
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        self.lines: list[tuple[float, str]] = []
        self._t = threading.Thread(target=self._read, daemon=True)
        self._t.start()

    def _read(self):
        for line in self.p.stderr:
            self.lines.append((time.monotonic(), line.rstrip("\n")))

    def wait_for(self, text, timeout=30.0, after=0.0):
        """Arrival time of the first stderr line containing ``text`` (arriving after ``after``)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for t, line in list(self.lines):
                if text in line and t >= after:
                    return t
            if self.p.poll() is not None and not self._t.is_alive():
                break
            time.sleep(0.01)
        raise AssertionError(f"{text!r} not seen in {self.args[:2]} stderr:\n" + self.text())

    def text(self):
        return "\n".join(line for _, line in self.lines)

    def finish(self, timeout=60.0):
        rc = self.p.wait(timeout=timeout)
        self._t.join(timeout=2.0)
        return rc

    def kill(self):
        if self.p.poll() is None:
            self.p.kill()
        try:
            self.p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            pass


def sim(topo, vehicle, record, duration, speed=0.0, extra=()):
    return Proc(["-m", "sitl", "--vehicle", vehicle, "--scenario", "paper", "--speed", str(speed),
                 "--duration", str(duration), "--record", str(record), *topo.args("sim"), *extra])


def ctl(topo, vehicle, index=1, extra=()):
    return Proc(["-m", "controller", "--vehicle", vehicle, "--scenario", "paper", "--pilot", PILOT,
                 "--controller", "wang_su_repaired", "--nominal-index", str(index), *topo.args("controller"),
                 *extra])


def reference_csv(path, duration, index=1):
    log = fly(build_plant(SC), make_controller(SC, "wang_su_repaired", index), make_trajectory(SC),
              duration, SC.control_dt)
    write_flightlog_csv(log, path)
    return Path(path).read_bytes()


def _kill_all(*procs):
    for p in procs:
        if p is not None:
            p.kill()


def _check_continuous(csv_bytes, n):
    lines = csv_bytes.decode().splitlines()
    assert lines[0] + "\n" == RECORD_HEADER
    rows = [line.split(",") for line in lines[1:]]
    assert len(rows) == n
    assert [int(r[0]) for r in rows] == list(range(n))
    t = np.array([float(r[1]) for r in rows])
    assert np.allclose(np.diff(t), SC.control_dt, rtol=0, atol=1e-12)


# ----------------------------------------------------------------------
def test_two_process_run_equals_inprocess_and_repeats(tmp_path):
    duration = 5.0
    expected = reference_csv(tmp_path / "inprocess.csv", duration)
    outs = []
    for run in range(2):
        topo = Topology.free()
        out = tmp_path / f"lockstep{run}.csv"
        s = c = None
        try:
            s = sim(topo, "1", out, duration)
            c = ctl(topo, "1")
            assert s.finish(120) == 0, s.text()
        finally:
            _kill_all(s, c)
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]  # run to run
    assert outs[0] == expected  # and equal to sitl.runtime.inprocess.fly, bit for bit
    _check_continuous(outs[0], int(round(duration / SC.control_dt)))


def test_two_simulations_side_by_side_no_crosstalk(tmp_path):
    duration = 3.0
    exp_a = reference_csv(tmp_path / "a_ref.csv", duration, index=1)
    exp_b = reference_csv(tmp_path / "b_ref.csv", duration, index=0)  # a different nominal model
    assert exp_a != exp_b
    ta, tb = Topology.free(), Topology.free()
    procs = []
    try:
        procs += [sim(ta, "a", tmp_path / "a.csv", duration), sim(tb, "b", tmp_path / "b.csv", duration)]
        procs += [ctl(ta, "a", index=1), ctl(tb, "b", index=0)]
        assert procs[0].finish(120) == 0, procs[0].text()
        assert procs[1].finish(120) == 0, procs[1].text()
    finally:
        _kill_all(*procs)
    assert (tmp_path / "a.csv").read_bytes() == exp_a
    assert (tmp_path / "b.csv").read_bytes() == exp_b


def test_controller_killed_and_restarted(tmp_path):
    duration = 4.0
    topo = Topology.free()
    out = tmp_path / "run.csv"
    s = c = c2 = None
    try:
        s = sim(topo, "1", out, duration, speed=1.0)
        c = ctl(topo, "1")
        s.wait_for("controller connected")
        time.sleep(1.0)
        c.p.kill()
        killed = time.monotonic()
        lost = s.wait_for("controller lost", timeout=5.0)
        assert lost - killed < 1.0, s.text()
        time.sleep(1.5)  # held: simulated time must not advance
        c.kill()
        c2 = ctl(topo, "1")
        resumed = s.wait_for("resuming", timeout=30.0, after=lost)
        assert s.finish(60) == 0, s.text()
    finally:
        _kill_all(s, c, c2)
    hold_line = next(line for t, line in s.lines if "controller lost" in line and "holding" in line)
    resume_line = next(line for t, line in s.lines if "resuming" in line)
    t_hold = float(hold_line.split("t=")[1].split()[0])
    t_resume = float(resume_line.split("t=")[1].split()[0])
    assert t_hold == t_resume  # the plant was held
    assert resumed - lost > 1.4
    _check_continuous(out.read_bytes(), int(round(duration / SC.control_dt)))


def test_late_reply_sigstop(tmp_path):
    duration = 3.0
    expected = reference_csv(tmp_path / "ref.csv", duration)
    topo = Topology.free()
    out = tmp_path / "run.csv"
    s = c = None
    try:
        s = sim(topo, "1", out, duration, speed=1.0)
        c = ctl(topo, "1")
        s.wait_for("controller connected")
        time.sleep(0.8)
        c.p.send_signal(signal.SIGSTOP)
        stopped = time.monotonic()
        late = s.wait_for("late", timeout=5.0)
        assert late - stopped < 1.0, s.text()
        time.sleep(1.5)
        c.p.send_signal(signal.SIGCONT)
        s.wait_for("resuming", timeout=30.0, after=late)
        assert s.finish(60) == 0, s.text()
    finally:
        if c is not None and c.p.poll() is None:
            c.p.send_signal(signal.SIGCONT)
        _kill_all(s, c)
    assert out.read_bytes() == expected  # the same controller went on: nothing changed


def test_garbage_payloads_rejected_run_goes_on(tmp_path):
    duration = 4.0
    expected = reference_csv(tmp_path / "ref.csv", duration)
    topo = Topology.free()
    out = tmp_path / "run.csv"
    s = c = None
    spies = []
    try:
        s = sim(topo, "1", out, duration, speed=1.0)
        c = ctl(topo, "1")
        s.wait_for("controller connected")
        keys = Keys("1")
        # insiders (the default credential of the state folder, as the processes use) in the roles whose keys
        # they put on: the access-control list would drop a command from anyone but the controller
        cred = ensure_credential(default_credential_path())
        both = (topo.sim_endpoint, topo.controller_endpoint)
        spy, as_ctl, as_sim, as_link = spies = [open_session(BusConfig(connect=ep, auth=ZenohAuth(cred, role)))
                                                for role, ep in (("observer", both), ("controller", both[:1]),
                                                                 ("sim", both[1:]), ("link", both[1:]))]
        got = {"status": [], "sim": []}
        spy.declare_subscriber(keys.status, lambda smp: got["status"].append(smp.payload.to_bytes()))
        spy.declare_subscriber(keys.sim, lambda smp: got["sim"].append(smp.payload.to_bytes()))
        cmd_pub = as_ctl.declare_publisher(keys.command)
        state_pub = as_sim.declare_publisher(keys.state)
        assert wait_matching(cmd_pub, 10.0) and wait_matching(state_pub, 10.0)
        import struct

        head = wire.CommandMsg(0, 0.0, 0.0, (0.0, 0.0, 0.0)).encode()[:4]
        junk_cmds = [b"garbage", b"", head + struct.pack("<Qd4d", 10**6, 0.0, math.nan, 0, 0, 0),
                     head + b"\x00" * 10, bytes(range(256))]
        junk_states = [b"nonsense", wire.StateMsg(0, 0.0, np.zeros(16)).encode()[:-3],
                       wire.encode_state(5, 0.0, np.full(16, np.inf), False)]
        for _ in range(20):
            for j in junk_cmds:
                cmd_pub.put(j)
            for j in junk_states:
                state_pub.put(j)
            time.sleep(0.02)
        # the controller answers requests on its queryable, garbage with INVALID
        replies = []
        for payload in (wire.ParamRequest(wire.ParamOp.LIST).encode(), b"\x00junk"):
            for r in as_link.get(keys.request, payload=payload, timeout=5.0):
                replies.append(wire.decode(r.ok.payload.to_bytes()))
        assert len(replies) == 2
        assert isinstance(replies[0], wire.ParamReply)
        assert isinstance(replies[1], wire.Reply) and replies[1].result == Result.INVALID
        assert replies[0].result == Result.ACCEPTED and len(replies[0].params) > 5
        assert s.finish(60) == 0, s.text()
        c.wait_for("rejected", timeout=5.0)
    finally:
        for x in spies:
            x.close()
        _kill_all(s, c)
    assert "malformed command" in s.text()
    assert out.read_bytes() == expected  # rejected payloads never reached plant or controller
    # telemetry seen by the spy: decimated controller status, sim status about twice a second
    status = [wire.StatusMsg.decode(b) for b in got["status"]]
    assert len(status) > 50
    seqs = [m.seq for m in status]
    assert seqs == sorted(seqs) and all(b - a >= 10 for a, b in zip(seqs, seqs[1:]))
    sims = [wire.SimStatusMsg.decode(b) for b in got["sim"]]
    assert len(sims) >= 3 and sims[-1].state == SimState.FINISHED


def test_bad_endpoint_is_a_user_error():
    p = Proc(["-m", "sitl", "--listen", "tcp/127.0.0.1:notaport", "--duration", "1"])
    try:
        assert p.finish(60) == 2
        assert "error" in p.text()
    finally:
        p.kill()
