"""sitl.runtime.launcher: free ports, child processes, a stack of the three real processes, `vtol-sitl up`."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from controller.transport.ports import free_tcp_port, free_udp_port, udp_port_free
from sitl.runtime.errors import LaunchError
from sitl.runtime.launcher import Stack, StackOptions
from sitl.runtime.process import ManagedProcess

ROOT = Path(__file__).resolve().parents[1]
# The bare controller on the paper's trajectory: needs no mission, flies at once.
TRACK = dict(sim_args=["--scenario", "paper", "-q"], controller_args=["--scenario", "paper", "--pilot", "track", "-q"])


def test_free_ports_are_free_and_a_bound_one_is_not():
    port = free_udp_port()
    assert udp_port_free(port)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", port))
        assert not udp_port_free(port)
        assert free_udp_port(avoid={port}) != port
    tcp = free_tcp_port()
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", tcp))  # free right now: it binds


def test_managed_process_reports_how_it_ended(tmp_path):
    mp = ManagedProcess("worker", [sys.executable, "-c", "print('hello'); print('bad thing happened'); raise SystemExit(3)"],
                        tmp_path / "w.log")
    mp.start()
    mp.proc.wait(10)
    assert mp.returncode == 3 and not mp.alive
    assert mp.why() == f"worker (pid {mp.pid}) exited with status 3: bad thing happened"
    assert mp.tail(5) == ["hello", "bad thing happened"]


def test_managed_process_stop_escalates_to_sigkill(tmp_path):
    code = "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); print('up', flush=True); time.sleep(60)"
    mp = ManagedProcess("stubborn", [sys.executable, "-c", code], tmp_path / "s.log")
    mp.start()
    try:
        deadline = time.monotonic() + 10
        while "up" not in "".join(mp.tail()) and time.monotonic() < deadline:
            time.sleep(0.05)
        t0 = time.monotonic()
        rc = mp.stop(grace=0.5)
        assert rc == -signal.SIGKILL
        assert 0.4 < time.monotonic() - t0 < 5
        assert "killed by SIGKILL" in mp.why()
    finally:
        if mp.alive:
            mp.proc.kill()


def test_managed_process_that_cannot_start(tmp_path):
    mp = ManagedProcess("ghost", [str(tmp_path / "no-such-program")], tmp_path / "g.log")
    with pytest.raises(LaunchError, match="cannot start ghost"):
        mp.start()


def test_stack_argv_gives_each_vehicle_its_own_ids_and_ports(tmp_path):
    stack = Stack(StackOptions(vehicles=3, log_dir=tmp_path, gcs_port=free_udp_port()))
    try:
        ports = stack.ports
        assert [p.sysid for p in ports] == [1, 2, 3] and [p.vehicle for p in ports] == ["1", "2", "3"]
        every = [q for p in ports for q in (p.sim_port, p.controller_port, p.mavlink_port, p.probe_port)]
        assert len(set(every)) == len(every)
        link = stack.argv("link", ports[1])
        assert link[link.index("--sysid") + 1] == "2" and link[link.index("--vehicle") + 1] == "2"
        assert link[link.index("--bind-port") + 1] == str(ports[1].mavlink_port)
        assert f"tcp/127.0.0.1:{ports[1].sim_port}" in link and f"tcp/127.0.0.1:{ports[1].controller_port}" in link
        sim = stack.argv("sim", ports[2])
        assert sim[sim.index("--listen") + 1] == f"tcp/127.0.0.1:{ports[2].sim_port}"
        text = stack.connection_text()
        assert f"udpin:127.0.0.1:{stack.options.gcs_port}" in text and "udpin://0.0.0.0:14540" in text
    finally:
        stack.stop()
    with pytest.raises(LaunchError, match="between 1 and 50"):
        Stack(StackOptions(vehicles=0, log_dir=tmp_path))


def test_up_writes_pxs_flight_logs_in_its_log_folder_by_the_wall_clock(tmp_path):
    from sitl.runtime.launcher import build_parser, up_options

    opts = up_options(build_parser().parse_args(["--logs", str(tmp_path), "--vehicles", "2", "--gcs-port",
                                                 str(free_udp_port())]))
    assert (opts.log_dir, opts.px4_logs, opts.utc_start, opts.flight_log) == (tmp_path, tmp_path / "log", "wall", None)
    stack = Stack(opts)
    try:
        one, two = (stack.argv("controller", p) for p in stack.ports)
        assert one[one.index("--log-dir") + 1] == str(tmp_path / "log")
        assert two[two.index("--log-dir") + 1] == str(tmp_path / "log-2")  # each vehicle its own
        assert one[one.index("--utc-start") + 1] == "wall" and "--ulog" not in one
        assert "log-n/" in stack.connection_text() and str(tmp_path / "log") in stack.connection_text()
    finally:
        stack.stop()


def test_stack_starts_watches_and_stops_the_real_processes(tmp_path):
    stack = Stack(StackOptions(speed=1.0, log_dir=tmp_path, gcs_port=free_udp_port(), mavsdk=False,
                               fixed_vehicle_ports=False, **TRACK))
    try:
        stack.start()
        names = [p.name for p in stack.processes]
        assert names == ["sim", "controller", "link"]
        assert all(p.alive for p in stack.processes)
        assert stack.dead() is None
        ctl = stack.processes[1]
        os.kill(ctl.pid, signal.SIGKILL)
        dead = stack.watch(poll=0.05, until=lambda: False)
        assert dead is ctl
        assert dead.why().startswith(f"controller (pid {ctl.pid}) was killed by SIGKILL")
    finally:
        results = dict(stack.stop())
    assert results["link"] == 0 and results["sim"] == 0  # stopped cleanly by SIGTERM
    assert not any(p.alive for p in stack.processes)


def test_stack_start_fails_with_the_reason_when_a_process_dies(tmp_path):
    bad = dict(TRACK, controller_args=["--controller", "no_such_controller"])
    stack = Stack(StackOptions(log_dir=tmp_path, gcs_port=free_udp_port(), mavsdk=False, fixed_vehicle_ports=False,
                               **bad))
    with pytest.raises(LaunchError, match=r"controller \(pid \d+\) exited with status 2"):
        stack.start()
    assert not any(p.alive for p in stack.processes)


def _start_up(tmp_path, *args):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-m", "sitl.cli", "up", "--logs", str(tmp_path), *args],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _stop_up(proc):
    """SIGTERM lets `up` stop its children (each in its own session); SIGKILL only if it hangs."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()


def _read_until(proc, marker, timeout=120.0):
    lines = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        if marker in line:
            return "".join(lines)
    raise AssertionError("".join(lines) + proc.stderr.read() if proc.poll() is not None else "".join(lines))


@pytest.mark.slow
def test_up_prints_connections_and_stops_all_on_ctrl_c(tmp_path):
    gcs = free_udp_port()
    proc = _start_up(tmp_path, "--vehicles", "2", "--gcs-port", str(gcs))
    try:
        text = _read_until(proc, "Ctrl-C stops")
        assert "2 vehicles up" in text
        assert f"mavproxy.py --master=udpin:127.0.0.1:{gcs}" in text
        assert "MAVLink system id 1" in text and "MAVLink system id 2" in text
        assert 'udpin://0.0.0.0:14540' in text
        # both vehicles' heartbeats reach the ground station port, with their own system ids
        from pymavlink.dialects.v20 import common as mavlink

        parser = mavlink.MAVLink(None)
        seen = set()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", gcs))
            s.settimeout(0.5)
            deadline = time.monotonic() + 10
            while seen != {1, 2} and time.monotonic() < deadline:
                try:
                    data = s.recv(65536)
                except socket.timeout:
                    continue
                for m in parser.parse_buffer(data) or []:
                    if m.get_type() == "HEARTBEAT":
                        seen.add(m.get_srcSystem())
        assert seen == {1, 2}
        os.kill(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=60)
        assert proc.returncode == 0, err
        assert "stopped link 1 (exit 0)" in out and "sim 2 (exit 0)" in out
    finally:
        _stop_up(proc)


@pytest.mark.slow
def test_up_says_which_process_died_and_why(tmp_path):
    gcs = free_udp_port()
    proc = _start_up(tmp_path, "--gcs-port", str(gcs), "--no-mavsdk")
    try:
        text = _read_until(proc, "Ctrl-C stops")
        sim_pid = int(re.search(r"sim \(pid (\d+)\)", text).group(1))  # the launcher says which pid is which
        os.kill(sim_pid, signal.SIGKILL)
        out, err = proc.communicate(timeout=60)
        assert proc.returncode == 1
        assert f"sim (pid {sim_pid}) was killed by SIGKILL" in err
        assert "stopped the others: link (0), controller (0)" in err
    finally:
        _stop_up(proc)


def test_children_stop_when_the_launcher_is_killed(tmp_path, busy_cores):
    """A launcher killed with SIGKILL leaves no process behind, with both cores busy (controller.transport.lifeline)."""
    gcs = free_udp_port()
    code = (
        "import sys, time; from pathlib import Path; from sitl.runtime.launcher import Stack, StackOptions\n"
        f"s = Stack(StackOptions(log_dir=Path({str(tmp_path)!r}), gcs_port={gcs}, mavsdk=False,"
        f" fixed_vehicle_ports=False, sim_args={TRACK['sim_args']!r}, controller_args={TRACK['controller_args']!r}))\n"
        "s.start(); print(' '.join(str(p.pid) for p in s.processes), flush=True); time.sleep(120)\n"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, text=True)
    pids = []
    try:
        pids = [int(p) for p in proc.stdout.readline().split()]
        assert len(pids) == 3
        proc.kill()
        proc.wait(10)
        deadline = time.monotonic() + 15
        alive = pids
        while alive and time.monotonic() < deadline:
            time.sleep(0.2)
            alive = [p for p in pids if _running(p)]
        assert alive == []
    finally:
        if proc.poll() is None:
            proc.kill()
        for p in pids:
            if _running(p):
                os.kill(p, signal.SIGKILL)


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False
