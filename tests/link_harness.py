"""Shared pieces of the MAVLink adapter tests: processes, ports, a pymavlink ground station.

Not a test module. Everything binds 127.0.0.1 and picks free ports; every
process started here is killed in ``finally`` by the context managers.
"""

from __future__ import annotations

import collections
import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")  # pymavlink: MAVLink 2 framing and extension fields
from pymavlink import mavutil  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def env() -> dict:
    e = dict(os.environ)
    e["PYTHONPATH"] = str(REPO) + os.pathsep + e.get("PYTHONPATH", "")
    e["PYTHONUNBUFFERED"] = "1"
    return e


@contextlib.contextmanager
def process(args: list[str], log_path: Path):
    """Start ``python <args>`` with output to ``log_path``; kill it (and only it) on exit."""
    log = open(log_path, "wb")
    p = subprocess.Popen([sys.executable, *args], cwd=REPO, env=env(), stdout=log, stderr=subprocess.STDOUT,
                         start_new_session=True)
    try:
        yield p
    finally:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(5)
        log.close()


@contextlib.contextmanager
def link_process(tmp_path: Path, gcs_port: int, *extra: str, name: str = "link"):
    """``python -m link`` sending to a ground station on udp 127.0.0.1:gcs_port."""
    with process(["-m", "link", "--mavlink", f"udpout:127.0.0.1:{gcs_port}", *extra],
                 tmp_path / f"{name}.log") as p:
        yield p


def gcs(port: int, sysid: int = 255, compid: int = 190):
    """A pymavlink ground station listening on udp 127.0.0.1:port (the adapter sends there)."""
    return mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=sysid, source_component=compid,
                                      dialect="common")


def wait_heartbeat(conn, timeout: float = 20.0, proc=None):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"adapter exited with {proc.returncode}")
        m = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
        if m is not None and m.get_srcSystem() == 1:
            conn.target_system, conn.target_component = 1, 1
            return m
    raise AssertionError("no HEARTBEAT from the adapter")


def recv(conn, types, timeout: float = 3.0, cond=None):
    """The next message of ``types`` (str or list) from system 1 satisfying ``cond``, or None."""
    types = [types] if isinstance(types, str) else list(types)
    deadline = time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            return None
        m = conn.recv_match(type=types, blocking=True, timeout=min(left, 0.5))
        if m is None or m.get_srcSystem() != 1:
            continue
        if cond is None or cond(m):
            return m


def collect(conn, seconds: float, types=None) -> list:
    out = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        m = conn.recv_match(type=types, blocking=True, timeout=0.1)
        if m is not None and m.get_srcSystem() == 1:
            out.append(m)
    return out


def drain(conn) -> None:
    while conn.recv_match(blocking=False) is not None:
        pass


def write_wpl(path: Path, home: tuple[float, float, float], items: list[tuple]) -> Path:
    """A QGC WPL 110 file: home as item 0, then (frame, command, p1, p2, p3, p4, x, y, z) rows."""
    lines = ["QGC WPL 110", f"0\t1\t0\t16\t0\t0\t0\t0\t{home[0]:.8f}\t{home[1]:.8f}\t{home[2]:.3f}\t1"]
    for i, (frame, cmd, p1, p2, p3, p4, x, y, z) in enumerate(items, start=1):
        lines.append(f"{i}\t0\t{frame}\t{cmd}\t{p1}\t{p2}\t{p3}\t{p4}\t{x:.8f}\t{y:.8f}\t{z:.3f}\t1")
    path.write_text("\n".join(lines) + "\n")
    return path


class StubVehicle:
    """The controller and simulator, as the adapter sees them over zenoh, scripted by a test.

    Answers ``Keys.request`` queries like a controller (missions stored whole,
    commands and parameters with bounds), holds the liveliness tokens, and
    publishes whatever state and status the test sets. It stands in for the
    other two processes so the adapter's MAVLink side can be tested alone;
    the end-to-end tests use the real ones.
    """

    def __init__(self, endpoint: str, vehicle: str = "1") -> None:
        import numpy as np
        import zenoh

        from controller.transport import wire
        from controller.model.enums import Result
        from controller.transport.keys import Keys
        from controller.transport.bus import BusConfig, open_session

        self.np, self.wire, self.zenoh = np, wire, zenoh
        self.keys = Keys(vehicle)
        self.session = open_session(BusConfig(connect=(endpoint,)))
        self.params = {"WS_K1": [2.0, 0.1, 10.0], "WS_K2": [3.0, 0.1, 10.0], "ESO_W0": [20.0, 1.0, 200.0]}
        self.missions: list = []
        self.commands: list = []
        self.mission_result = Result.ACCEPTED
        self.command_result = Result.ACCEPTED
        self.queryable = self.session.declare_queryable(self.keys.request, self._on_query)
        self.tokens = {}
        self.alive("controller")
        self.alive("sim")

    def alive(self, role: str) -> None:
        self.tokens[role] = self.session.liveliness().declare_token(self.keys.alive(role))

    def dead(self, role: str) -> None:
        self.tokens.pop(role).undeclare()

    def _on_query(self, query) -> None:
        wire = self.wire
        try:
            req = wire.decode(query.payload.to_bytes())
        except wire.WireError as exc:
            query.reply_err(str(exc).encode())
            return
        if isinstance(req, wire.MissionRequest):
            self.missions.append(req)
            rep = wire.Reply(self.mission_result, "" if self.mission_result == 0 else "stub says no")
        elif isinstance(req, wire.CommandRequest):
            self.commands.append(req)
            rep = wire.Reply(self.command_result)
        elif isinstance(req, wire.ParamRequest):
            rep = self._param(req)
        else:
            query.reply_err(b"unexpected")
            return
        query.reply(query.key_expr, rep.encode())

    def _param(self, req):
        wire = self.wire
        from controller.model.enums import Result

        table = tuple((n, v[0]) for n, v in self.params.items())
        if req.op == wire.ParamOp.LIST:
            return wire.ParamReply(Result.ACCEPTED, table)
        if req.name not in self.params:
            return wire.ParamReply(Result.UNKNOWN, (), f"no parameter {req.name}")
        p = self.params[req.name]
        if req.op == wire.ParamOp.GET:
            return wire.ParamReply(Result.ACCEPTED, ((req.name, p[0]),))
        if not p[1] <= req.value <= p[2]:
            return wire.ParamReply(Result.INVALID, (), f"outside [{p[1]}, {p[2]}]")
        p[0] = req.value
        return wire.ParamReply(Result.ACCEPTED, ((req.name, p[0]),))

    def state(self, seq: int, t: float, pos_ned=(0.0, 0.0, 0.0), vel_ned=(0.0, 0.0, 0.0), sigma=(0.0, 0.0, 0.0),
              on_ground=True) -> None:
        x = self.np.zeros(16)
        x[0:3], x[3:6], x[6:9] = pos_ned, vel_ned, sigma
        self.session.put(self.keys.telemetry, self.wire.StateMsg(seq, t, x, on_ground).encode())

    def status(self, seq: int, t: float, mode, armed: bool, mission_id: int = 0, current: int = -1,
               reached: int = -1, dist=(0.1, 0.2, 0.3)) -> None:
        np = self.np
        ref = np.zeros(18)
        ref[0:3] = (1.0, 2.0, -3.0)
        msg = self.wire.StatusMsg(seq, t, mode, armed, mission_id, current, reached, ref, np.array(dist),
                                  np.array([0.01, 0.02, 0.03]), 39.2, np.zeros(3))
        self.session.put(self.keys.status, msg.encode())

    def event(self, text: str, severity: int = 6) -> None:
        self.session.put(self.keys.event, self.wire.EventMsg(self.wire.Severity(severity), "controller", text).encode())

    def close(self) -> None:
        self.session.close()


class LinkRig:
    """A running adapter, a ground station on its udpout port and (optionally) a stub vehicle."""

    def __init__(self, tmp_path: Path, *extra: str, stub: bool = False) -> None:
        self.tmp = tmp_path
        self.gcs_port = free_udp_port()
        self.zenoh_port = free_tcp_port()
        self.tlog = tmp_path / "link.tlog"
        self.args = ["--listen", f"tcp/127.0.0.1:{self.zenoh_port}", "--tlog", str(self.tlog),
                     "--request-timeout", "1.0", "--mission-store", str(tmp_path / "mission.json"), *extra]
        self._cm = link_process(tmp_path, self.gcs_port, *self.args)
        self.conn = gcs(self.gcs_port)
        self.proc = self._cm.__enter__()
        self.stub = None
        try:
            wait_heartbeat(self.conn, proc=self.proc)
            if stub:
                self.stub = StubVehicle(f"tcp/127.0.0.1:{self.zenoh_port}")
                deadline = time.monotonic() + 10
                while time.monotonic() < deadline:  # wait for the adapter to see both tokens
                    hb = recv(self.conn, "HEARTBEAT", 1.0)
                    if hb is not None and hb.system_status == mavutil.mavlink.MAV_STATE_STANDBY:
                        break
                else:
                    raise AssertionError("the adapter never saw the stub vehicle")
        except BaseException:
            self.close()
            raise

    def link_address(self) -> tuple[str, int]:
        """Where the adapter's socket is (from its first log line)."""
        import re

        deadline = time.monotonic() + 5
        while time.monotonic() < deadline:
            m = re.search(r"on udp ([0-9.]+):(\d+)", self.log_text())
            if m:
                return m.group(1), int(m.group(2))
            time.sleep(0.05)
        raise AssertionError("adapter address not in its log")

    def log_text(self) -> str:
        return (self.tmp / "link.log").read_text(errors="replace")

    def close(self) -> None:
        try:
            if self.stub is not None:
                self.stub.close()
        finally:
            self.conn.close()
            self._cm.__exit__(None, None, None)


class Stack:
    """The three real processes (simulator, controller, adapter) on free ports, restartable one by one."""

    def __init__(self, tmp_path: Path, *, speed: float = 0.0, link_args=(), sim_args=(), controller_args=()):
        from controller.transport.bus import Topology

        self.topo = Topology.free()
        self.gcs_port = free_udp_port()
        self.tmp = tmp_path
        self.tlog = tmp_path / "flight.tlog"
        self.cmds = {
            "sim": ["-m", "sitl", "--speed", f"{speed:g}", *self.topo.args("sim"), *sim_args],
            "controller": ["-m", "controller", *self.topo.args("controller"), *controller_args],
            "link": ["-m", "link", *self.topo.args("link"), "--mavlink", f"udpout:127.0.0.1:{self.gcs_port}",
                     "--tlog", str(self.tlog), "--mission-store", str(tmp_path / "mission.json"), *link_args],
        }
        self.procs: dict[str, subprocess.Popen] = {}
        self._cms: list = []
        self.starts = {r: 0 for r in self.cmds}

    def start(self, role: str) -> subprocess.Popen:
        n = self.starts[role]
        self.starts[role] += 1
        cm = process(self.cmds[role], self.tmp / (f"{role}.log" if n == 0 else f"{role}.{n}.log"))
        self.procs[role] = cm.__enter__()
        self._cms.append(cm)
        return self.procs[role]

    def kill(self, role: str) -> None:
        p = self.procs[role]
        if p.poll() is None:
            p.kill()
            p.wait(10)

    def log(self, role: str) -> str:
        return "".join(f.read_text(errors="replace") for f in sorted(self.tmp.glob(f"{role}*.log")))

    def close(self) -> None:
        while self._cms:
            self._cms.pop().__exit__(None, None, None)


@contextlib.contextmanager
def stack(tmp_path: Path, **kw):
    """A started :class:`Stack`, closed (every process killed) on exit."""
    s = Stack(tmp_path, **kw)
    try:
        for role in ("sim", "controller", "link"):
            s.start(role)
        yield s
    finally:
        s.close()


def upload(conn, items, *, timeout=3.0):
    """Upload like a ground station: answer each request; return the final MISSION_ACK (or None)."""
    return upload_with(conn, items, lambda seq, times_asked: [items[seq]], timeout)[0]


def upload_with(conn, items, on_request, timeout=10.0):
    """Upload answering each MISSION_REQUEST(_INT) with ``on_request(seq, times_asked) -> [frames]``.

    Returns ``(final MISSION_ACK or None, Counter of how often each seq was asked for)``.
    """
    drain(conn)
    asked = collections.Counter()
    conn.mav.mission_count_send(1, 1, len(items), 0)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = recv(conn, ["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], 1.0)
        if m is None:
            continue
        if m.get_type() == "MISSION_ACK":
            return m, asked
        asked[m.seq] += 1
        for f in on_request(m.seq, asked[m.seq]):
            conn.mav.send(f)
    return None, asked


def download(conn, as_int=True):
    """Download like a ground station: the vehicle's items, in order (MISSION_ITEM_INT or legacy MISSION_ITEM)."""
    drain(conn)
    conn.mav.mission_request_list_send(1, 1, 0)
    cnt = recv(conn, "MISSION_COUNT", 3.0)
    assert cnt is not None
    out = []
    for s in range(cnt.count):
        if as_int:
            conn.mav.mission_request_int_send(1, 1, s, 0)
        else:
            conn.mav.mission_request_send(1, 1, s, 0)
        m = recv(conn, "MISSION_ITEM_INT" if as_int else "MISSION_ITEM", 3.0, lambda m, s=s: m.seq == s)
        assert m is not None, f"no item {s}"
        out.append(m)
    conn.mav.mission_ack_send(1, 1, 0, 0)
    return out
