"""Shared pieces of the MAVLink adapter tests: processes, a stub vehicle, mission items, fuzz frames, MAVProxy.

Not a test module. Everything binds 127.0.0.1 and picks free ports
(:mod:`controller.transport.ports`); every process is a launcher
:class:`~sitl.runtime.launcher.ManagedProcess` (its log, its own session,
SIGTERM then SIGKILL), stopped in ``finally`` by the context managers. The
ground station is the one client, :class:`link.gcs.GroundStation`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import math
import os
import queue
import random
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")  # pymavlink: MAVLink 2 framing and extension fields
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from pymavlink import mavwp  # noqa: E402
from pymavlink.dialects.v20 import common as M  # noqa: E402

from controller.transport.access import (  # noqa: E402
    CREDENTIAL_FILE, Credential, ZenohAuth, default_credential_path, ensure_credential, make_credential)
from controller.params import DataclassParams, ParamServer, param, param_table  # noqa: E402
from controller.transport.bus import BusConfig, Topology, open_session  # noqa: E402
from controller.transport.ports import free_tcp_port, free_udp_port  # noqa: E402
from link.gcs import GroundStation  # noqa: E402
from link.mission.item import Item  # noqa: E402
from sitl.runtime.launcher import ManagedProcess, child_env  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
HOME = (47.397742, 8.545594, 488.0)  # the adapter's default home
REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


# ------------------------------------------------------------------ processes
def env() -> dict:
    """The environment of a child process (this checkout first on PYTHONPATH)."""
    return child_env()


@contextlib.contextmanager
def process(args: list[str], log_path: Path, name: str | None = None):
    """``python <args>`` with output to ``log_path``, a :class:`ManagedProcess`; stopped (and only it) on exit."""
    mp = ManagedProcess(name or Path(log_path).stem, [sys.executable, *args], log_path, env=env(), cwd=str(REPO))
    mp.start()
    try:
        yield mp
    finally:
        mp.stop()


def alive(proc: ManagedProcess):
    """A ``check`` for the ground station's waits: fails at once when ``proc`` has ended."""
    def check() -> None:
        if not proc.alive:
            raise AssertionError(proc.why())
    return check


def credential(folder: Path) -> Credential:
    """A new zenoh credential in ``folder`` (as the launcher makes one per run)."""
    return make_credential(Path(folder) / CREDENTIAL_FILE)


def default_credential() -> Credential:
    """The credential that processes started without ``--zenoh-credential`` use (the session's state folder)."""
    return ensure_credential(default_credential_path())


def session(cred: Credential, role: str, *endpoints: str):
    """A zenoh session authenticated as ``role`` (``observer``, ``sim``, ``controller``, ``link``)."""
    return open_session(BusConfig(connect=tuple(endpoints), auth=ZenohAuth(cred, role)))


# ------------------------------------------------------------------ ground station
def ground_station(port: int, **kw) -> GroundStation:
    """A ground station listening on udp 127.0.0.1:port (where the adapter sends)."""
    return GroundStation(f"udpin:127.0.0.1:{port}", **kw)


def wait_heartbeat(gcs: GroundStation, proc: ManagedProcess, timeout: float = 20.0):
    return gcs.wait_heartbeat(timeout, check=alive(proc))


def wait_ready(gcs: GroundStation, proc: ManagedProcess, timeout: float = 60.0) -> None:
    """STANDBY with a position: the stack is up."""
    gcs.wait_ready(timeout, check=alive(proc))


def never_armed(gcs: GroundStation, within: float = 3.0) -> bool:
    """No HEARTBEAT of the next ``within`` s (at least two of them) shows the vehicle armed."""
    gcs.drain()
    beats = gcs.collect(within, "HEARTBEAT")
    deadline = time.monotonic() + 10.0
    while len(beats) < 2 and time.monotonic() < deadline:  # a busy machine: at least two heartbeats
        hb = gcs.wait("HEARTBEAT", max(0.1, deadline - time.monotonic()))
        if hb is not None:
            beats.append(hb)
    assert beats, "no HEARTBEAT"
    return not any(hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED for hb in beats)


# ------------------------------------------------------------------ mission items
def item(seq, cmd=M.MAV_CMD_NAV_WAYPOINT, frame=REL, p1=0.0, p2=0.0, p3=0.0, p4=math.nan,
         lat=HOME[0] + 0.0001, lon=HOME[1], z=10.0, as_int=True, mission_type=M.MAV_MISSION_TYPE_MISSION):
    """A MISSION_ITEM_INT (or, ``as_int=False``, MISSION_ITEM) of ``mission_type`` as a ground station sends it."""
    it = Item(cmd, frame, (p1, p2, p3, p4), lat, lon, z)
    return it.to_int(seq, mission_type=mission_type) if as_int else it.to_float(seq, mission_type=mission_type)


def mission_items(path: Path) -> list:
    """A QGC WPL file as MAVProxy's ``wp load`` uploads it (read by pymavlink): home as seq 0, MISSION_ITEM_INT."""
    wl = mavwp.MAVWPLoader()
    wl.load(str(path))
    return [Item(w.command, w.frame, (w.param1, w.param2, w.param3, w.param4), w.x, w.y, w.z, w.autocontinue,
                 w.current).to_int(w.seq) for w in (wl.wp(i) for i in range(wl.count()))]


def fields(m) -> dict:
    """A mission item message as it travels (floats as float32, NaN as None), without its target."""
    d = m.to_dict()
    for k in ("mavpackettype", "target_system", "target_component"):
        d.pop(k, None)
    return {k: (None if isinstance(v, float) and math.isnan(v) else float(np.float32(v)) if isinstance(v, float)
                else v) for k, v in d.items()}


# ------------------------------------------------------------------ fuzzing
_SPECIAL = [float("nan"), float("inf"), -float("inf"), 1e38, -1e38, 0.0, -0.0, 1.0, 21196.0, 4.0]
_INT_RANGE = {"int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, 32767), "uint16_t": (0, 65535),
              "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1), "int64_t": (-2**63, 2**63 - 1),
              "uint64_t": (0, 2**64 - 1)}


def _value(rng: random.Random, ftype: str):
    if ftype in ("float", "double"):
        return rng.choice(_SPECIAL) if rng.random() < 0.5 else rng.uniform(-1e4, 1e4)
    lo, hi = _INT_RANGE[ftype.replace("_mavlink_version", "")]
    r = rng.random()
    if r < 0.3:
        return rng.choice([lo, hi, 0, 1])
    if r < 0.6:
        return rng.randrange(max(lo, -3), min(hi, 600) + 1)
    return rng.randint(lo, hi)


#: The mission types and the commands a fuzzed mission item is drawn from, often (the rest are random numbers).
FUZZ_MISSION_TYPES = (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY,
                      M.MAV_MISSION_TYPE_ALL)
FUZZ_ITEM_COMMANDS = (
    M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_VTOL_TAKEOFF, M.MAV_CMD_NAV_LAND,
    M.MAV_CMD_NAV_VTOL_LAND, M.MAV_CMD_NAV_LOITER_UNLIM, M.MAV_CMD_NAV_LOITER_TURNS, M.MAV_CMD_NAV_LOITER_TIME,
    M.MAV_CMD_NAV_DELAY, M.MAV_CMD_DO_JUMP, M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_CMD_DO_CHANGE_SPEED,
    M.MAV_CMD_DO_SET_CAM_TRIGG_DIST, M.MAV_CMD_DO_MOUNT_CONTROL, M.MAV_CMD_DO_SET_ROI_LOCATION,
    M.MAV_CMD_CONDITION_GATE, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
    M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, M.MAV_CMD_NAV_FENCE_RETURN_POINT,
    M.MAV_CMD_NAV_RALLY_POINT,
)


def valid_frame(rng: random.Random, msg_id: int, sysid=255, compid=190, target=(1, 1)) -> bytes:
    """A well-formed frame of ``msg_id`` (packed by pymavlink) with random, often absurd, field values.

    A ``mission_type`` is often one of the three types (or ALL), a mission
    item's ``command`` often one the vehicle knows (mission, fence, rally).
    """
    cls = M.mavlink_map[msg_id]
    args = []
    alens = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    for name, ftype in zip(cls.fieldnames, cls.fieldtypes):
        alen = alens[name]
        if name == "target_system" and rng.random() < 0.9:
            args.append(target[0])
        elif name == "target_component" and rng.random() < 0.9:
            args.append(rng.choice([target[1], 0]))
        elif name == "mission_type" and rng.random() < 0.7:
            args.append(rng.choice(FUZZ_MISSION_TYPES))
        elif name == "command" and cls.msgname.startswith("MISSION_ITEM") and rng.random() < 0.6:
            args.append(rng.choice(FUZZ_ITEM_COMMANDS))
        elif ftype == "char":
            args.append(bytes(rng.choice([rng.randbytes(alen), b"WS_K1", b""]))[:alen])
        elif alen:
            args.append([_value(rng, ftype) for _ in range(alen)])
        else:
            args.append(_value(rng, ftype))
    msg = cls(*args)
    return msg.pack(M.MAVLink(None, sysid, compid))


# ------------------------------------------------------------------ MAVProxy
class MAVProxy:
    def __init__(self, port: int, cwd, home) -> None:
        exe = shutil.which("mavproxy.py")
        if exe is None:
            pytest.skip("MAVProxy not installed")
        env = dict(os.environ)
        env["HOME"] = str(home)
        self.p = subprocess.Popen([exe, f"--master=udpin:127.0.0.1:{port}", "--source-system=255"],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                  cwd=cwd, env=env, text=True, bufsize=1, start_new_session=True)
        self.lines: list[str] = []
        self._q: queue.Queue = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()
        self._pos = 0

    def _read(self) -> None:
        for line in self.p.stdout:
            self._q.put(line.rstrip("\n"))
        self._q.put(None)

    def send(self, cmd: str) -> None:
        self.p.stdin.write(cmd + "\n")
        self.p.stdin.flush()

    def expect(self, pattern: str, timeout: float = 30.0) -> re.Match:
        """The first line from now on matching ``pattern`` (regex)."""
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout
        while True:
            while self._pos < len(self.lines):
                m = rx.search(self.lines[self._pos])
                self._pos += 1
                if m:
                    return m
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"MAVProxy never printed /{pattern}/; last lines:\n"
                                     + "\n".join(self.lines[-30:]))
            try:
                line = self._q.get(timeout=min(left, 0.5))
            except queue.Empty:
                continue
            if line is None:
                raise AssertionError("MAVProxy exited; output:\n" + "\n".join(self.lines[-30:]))
            self.lines.append(line)

    def close(self) -> None:
        try:
            self.p.stdin.close()  # MAVProxy exits at EOF
            self.p.wait(10)
        except Exception:
            pass
        if self.p.poll() is None:
            self.p.kill()
            self.p.wait(5)


# ------------------------------------------------------------------ the stub vehicle and the rigs
def stub_params(name: str, rows: dict):
    """A frozen parameters dataclass ``name`` with one :func:`controller.params.param` field per row
    ``{param_name: (default, lo, hi, unit)}``, in that order; its default instance."""
    fields = [(n.lower(), float, param(v, n, lo, hi, unit, "a stub parameter")) for n, (v, lo, hi, unit) in rows.items()]
    return dataclasses.make_dataclass(name, fields, frozen=True)()


class StubVehicle:
    """The controller and simulator, as the adapter sees them over zenoh, scripted by a test.

    Answers ``Keys.request`` queries like a controller (missions, fences and
    rally points stored whole, commands and parameters with bounds), holds the liveliness tokens, and
    publishes whatever state and status the test sets. It stands in for the
    other two processes so the adapter's MAVLink side can be tested alone;
    the end-to-end tests use the real ones.
    """

    def __init__(self, endpoint: str, cred: Credential, vehicle: str = "1") -> None:
        import numpy as np
        import zenoh

        from controller.transport import wire
        from controller.model.enums import Result
        from controller.transport.keys import Keys

        self.np, self.wire, self.zenoh = np, wire, zenoh
        self.keys = Keys(vehicle)
        # two sessions, one per role it plays (the adapter's access control checks who puts what)
        self.session = session(cred, "controller", endpoint)
        self.sim_session = session(cred, "sim", endpoint)
        # its parameters: declared and served as the controller's and the simulator's are (controller.params)
        self.gains = stub_params("StubGains", {"WS_K1": (2.0, 0.1, 10.0, "1/s"), "WS_K2": (3.0, 0.1, 10.0, "1/s"),
                                               "ESO_W0": (20.0, 1.0, 200.0, "rad/s")})
        self.sim_settings = stub_params("StubSimSettings", {"SIM_BAT_DRAIN": (0.0, 0.0, 86400.0, "s")})
        self.param_server = ParamServer(DataclassParams(self, "gains"))
        self.sim_param_server = ParamServer(DataclassParams(self, "sim_settings"))
        self.missions: list = []
        self.commands: list = []
        self.fences: list = []
        self.rallies: list = []
        self.mission_result = Result.ACCEPTED
        self.command_result = Result.ACCEPTED
        self.fence_result = Result.ACCEPTED
        self.rally_result = Result.ACCEPTED
        self.queryable = self.session.declare_queryable(self.keys.request, self._on_query)
        self.setpoints: list = []  # what the adapter published on Keys.setpoint, decoded
        self._sim_q = self.sim_session.declare_queryable(self.keys.sim_params, self._on_sim_params)
        self._sp_sub = self.session.declare_subscriber(
            self.keys.setpoint, lambda s: self.setpoints.append(self.wire.decode(s.payload.to_bytes())))
        self.tokens = {}
        self.alive("controller")
        self.alive("sim")

    def alive(self, role: str) -> None:
        s = self.sim_session if role == "sim" else self.session
        self.tokens[role] = s.liveliness().declare_token(self.keys.alive(role))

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
        elif isinstance(req, (wire.FenceRequest, wire.RallyRequest)):
            fence = isinstance(req, wire.FenceRequest)
            (self.fences if fence else self.rallies).append(req)
            result = self.fence_result if fence else self.rally_result
            rep = wire.Reply(result, "" if result == 0 else "stub says no")
        elif isinstance(req, wire.ParamRequest):
            rep = self.param_server.handle(req)
        else:
            query.reply_err(b"unexpected")
            return
        query.reply(query.key_expr, rep.encode())

    def _on_sim_params(self, query) -> None:
        query.reply(query.key_expr, self.sim_param_server.answer(query.payload.to_bytes()))

    def param(self, name: str) -> float:
        """The value in force of a controller or simulator parameter of the stub."""
        return dict(self.param_server.params() + self.sim_param_server.params())[name]

    def add_params(self, rows: dict) -> None:
        """More controller parameters, ``{name: (value, lo, hi, unit)}``, after the ones it has."""
        now = {s.name: (getattr(self.gains, s.field), s.lo, s.hi, s.unit) for s in param_table(type(self.gains))}
        self.gains = stub_params("StubGains", {**now, **rows})

    def state(self, seq: int, t: float, pos_ned=(0.0, 0.0, 0.0), vel_ned=(0.0, 0.0, 0.0), sigma=(0.0, 0.0, 0.0),
              on_ground=True) -> None:
        x = self.np.zeros(16)
        x[0:3], x[3:6], x[6:9] = pos_ned, vel_ned, sigma
        self.sim_session.put(self.keys.telemetry, self.wire.StateMsg(seq, t, x, on_ground).encode())

    def status(self, seq: int, t: float, mode, armed: bool, mission_id: int = 0, current: int = -1,
               reached: int = -1, dist=(0.1, 0.2, 0.3), **extra) -> None:
        np = self.np
        ref = np.zeros(18)
        ref[0:3] = (1.0, 2.0, -3.0)
        msg = self.wire.StatusMsg(seq, t, mode, armed, mission_id, current, reached, ref, np.array(dist),
                                  np.array([0.01, 0.02, 0.03]), 39.2, np.zeros(3), **extra)
        self.session.put(self.keys.status, msg.encode())

    def battery(self, t: float, voltage_v: float = 15.6, current_a: float = 12.0, remaining: float = 0.8) -> None:
        self.sim_session.put(self.keys.battery, self.wire.BatteryMsg(t, voltage_v, current_a, remaining, 100.0,
                                                                 4.0).encode())

    def event(self, text: str, severity: int = 6) -> None:
        self.session.put(self.keys.event, self.wire.EventMsg(self.wire.Severity(severity), "controller", text).encode())

    def close(self) -> None:
        self.session.close()
        self.sim_session.close()


class LinkRig:
    """A running adapter, a ground station on its udpout port and (optionally) a stub vehicle."""

    def __init__(self, tmp_path: Path, *extra: str, stub: bool = False) -> None:
        self.tmp = tmp_path
        self.gcs_port = free_udp_port()
        self.zenoh_port = free_tcp_port()
        self.tlog = tmp_path / "link.tlog"
        self.cred = credential(tmp_path)
        self.args = ["-m", "link", "--mavlink", f"udpout:127.0.0.1:{self.gcs_port}",
                     "--listen", f"tcp/127.0.0.1:{self.zenoh_port}", "--tlog", str(self.tlog),
                     "--zenoh-credential", str(self.cred.path),
                     "--request-timeout", "1.0", "--mission-store", str(tmp_path / "mission.json"), *extra]
        self._cm = process(self.args, tmp_path / "link.log")
        self.gcs = ground_station(self.gcs_port)
        self.proc = self._cm.__enter__()
        self.stub = None
        try:
            wait_heartbeat(self.gcs, self.proc)
            if stub:
                self.stub = StubVehicle(f"tcp/127.0.0.1:{self.zenoh_port}", self.cred)
                # the adapter sees both tokens: STANDBY
                self.gcs.wait_heartbeat(10.0, ready=True, check=alive(self.proc))
        except BaseException:
            self.close()
            raise

    def link_address(self) -> tuple[str, int]:
        """Where the adapter's socket is (from its first log line)."""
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
            self.gcs.close()
            self._cm.__exit__(None, None, None)


class Stack:
    """The three real processes (simulator, controller, adapter) on free ports, restartable one by one."""

    def __init__(self, tmp_path: Path, *, speed: float = 0.0, link_args=(), sim_args=(), controller_args=()):
        self.topo = Topology.free()
        self.gcs_port = free_udp_port()
        self.tmp = tmp_path
        self.tlog = tmp_path / "flight.tlog"
        self.cred = credential(tmp_path)  # per run, as the launcher does
        auth = ("--zenoh-credential", str(self.cred.path))
        self.cmds = {
            "sim": ["-m", "sitl", "--speed", f"{speed:g}", *self.topo.args("sim"), *auth, *sim_args],
            "controller": ["-m", "controller", *self.topo.args("controller"), *auth, *controller_args],
            "link": ["-m", "link", *self.topo.args("link"), *auth, "--mavlink", f"udpout:127.0.0.1:{self.gcs_port}",
                     "--tlog", str(self.tlog), "--mission-store", str(tmp_path / "mission.json"), *link_args],
        }
        self.procs: dict[str, ManagedProcess] = {}
        self.starts = {r: 0 for r in self.cmds}
        self.gcs: GroundStation | None = None  # the fixtures' ground station, when they keep one here

    def start(self, role: str) -> ManagedProcess:
        """Start (or start again) ``role``; each start has its own log."""
        n = self.starts[role]
        self.starts[role] += 1
        mp = ManagedProcess(role, [sys.executable, *self.cmds[role]],
                            self.tmp / (f"{role}.log" if n == 0 else f"{role}.{n}.log"), env=env(), cwd=str(REPO))
        mp.start()
        self.procs[role] = mp
        return mp

    def kill(self, role: str) -> None:
        """SIGKILL ``role`` (no goodbye: only zenoh liveliness tells the others)."""
        mp = self.procs[role]
        mp.signal(signal.SIGKILL)
        mp.proc.wait(10)

    def log(self, role: str) -> str:
        return "".join(f.read_text(errors="replace") for f in sorted(self.tmp.glob(f"{role}*.log")))

    def session(self, role: str, *endpoints: str):
        """A zenoh session of this run's credential as ``role``, to the simulator and the controller by default."""
        return session(self.cred, role, *(endpoints or (self.topo.sim_endpoint, self.topo.controller_endpoint)))

    def link_address(self) -> tuple[str, int]:
        """Where the adapter's socket is (from its log)."""
        m = re.search(r"on udp ([0-9.]+):(\d+)", self.log("link"))
        assert m, self.log("link")
        return m.group(1), int(m.group(2))

    def close(self) -> None:
        for role in ("link", "controller", "sim"):
            if role in self.procs:
                self.procs[role].stop()


@contextlib.contextmanager
def stack(tmp_path: Path, **kw):
    """A started :class:`Stack`, closed (every process stopped) on exit."""
    s = Stack(tmp_path, **kw)
    try:
        for role in ("sim", "controller", "link"):
            s.start(role)
        yield s
    finally:
        s.close()


@functools.lru_cache(maxsize=1)
def handled_message_ids() -> tuple[int, ...]:
    """The MAVLink ids of every message the adapter has a handler for (its dispatch table's, so fuzzers
    cover each new handler without being told)."""
    from pymavlink.dialects.v20 import common as M

    from link.adapter import Adapter
    from link.config import Endpoint, LinkConfig

    a = Adapter(LinkConfig(mavlink=Endpoint("udpin", "127.0.0.1", 0)))
    try:
        names = set(a.dispatch_table())
    finally:
        a.close()
    return tuple(sorted(mid for mid, cls in M.mavlink_map.items() if cls.msgname in names))


@contextlib.contextmanager
def signed_stack(tmp_path: Path, passphrase: str, *link_args: str):
    """A started :class:`Stack` whose adapter signs with ``passphrase``, and a ready ground station with the key.

    ``s.gcs`` is the ground station (closed on exit, whichever one it is then).
    """
    from link.signing import passphrase_to_key

    keyfile = Path(tmp_path) / "signing.key"
    keyfile.write_text(passphrase + "\n")
    with stack(tmp_path, speed=1.0, link_args=("--signing-key", str(keyfile), *link_args)) as s:
        s.gcs = gcs = ground_station(s.gcs_port)
        try:
            gcs.setup_signing(passphrase_to_key(passphrase), sign_outgoing=True)
            gcs.wait_heartbeat(90.0, ready=True, check=alive(s.procs["link"]))
            yield s
        finally:
            for g in {id(gcs): gcs, id(s.gcs): s.gcs}.values():
                g.close()
