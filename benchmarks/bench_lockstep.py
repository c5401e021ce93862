"""Lockstep benchmark: in-process vs two-process over zenoh vs the raw zenoh round trip, in ONE run.

    python benchmarks/bench_lockstep.py [--chunks 10] [--steps 1000] [--raw 1000] [--variants]

Prints:

1. in-process real-time factor: ``sitl.runtime.inprocess.fly_in_process`` of the paper scenario
   (1 kHz RK4 plant, 500 Hz Wang-Su controller), no transport;
2. in-memory lockstep: the scheduler and the controller node's loop with the
   same pilot as the processes (``controller.autopilot.manager.Autopilot`` in
   Mode.TRACK) and no transport: the same compute as the two-process run;
3. raw zenoh round trip between two processes with the lockstep's payload
   sizes (157-byte state out, 52-byte command back) and the same session
   settings (peer, the unix socket of the default topology, lowlatency,
   express, FIFO ``recv()`` at both ends, an echo that does nothing else);
4. two-process lockstep real-time factor: this process runs
   ``sitl.runtime.node.SimServer``, a child runs ``python -m controller``;
5. the ratios: per-step transport overhead (two-process step minus
   in-memory step) over the raw round trip.

The four measurements are interleaved in chunks (all children stay up) and
each figure is the median of its chunk means, so a change of machine load
hits all of them alike. ``--variants`` adds the alternatives that were
measured to choose the defaults; ``--auth`` only those of zenoh's
authentication: the default (user/password and the access-control
list, as every process of the stack runs), no authentication (before issue
15), user/password without the list, and TLS with client and server
certificates made for the run (over TCP: TLS needs it), for the raw round
trip and the two-process step, each interleaved with the default.

Every session here authenticates as the stack's do (``--zenoh-credential``,
a credential made for the run).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from controller.transport.access import ZenohAuth, make_credential  # noqa: E402
from controller.transport.bus import BusConfig, LivelinessWatch, Topology, open_session, tcp_endpoint  # noqa: E402
from controller.transport.ports import free_tcp_port  # noqa: E402
import numpy as np  # noqa: E402

from controller.transport import wire  # noqa: E402
from controller.transport.keys import Keys  # noqa: E402

STATE_BYTES = len(wire.StateMsg(0, 0.0, np.zeros(16)).encode())  # 157
COMMAND_BYTES = len(wire.CommandMsg(0, 0.0, 0.0, (0.0, 0.0, 0.0)).encode())  # 52
CONTROL_DT = 0.002
PIN = False  # set by main(): simulator side on core 0, controller / echo on core 1
KEYS = Keys("bench")


AUTHS = ("usrpwd", "none", "usrpwd-noacl", "tls")  # usrpwd: user/password + access control, the default
# this run's credential and certificates, shared with the children
_OWN_WORK = "VTOL_BENCH_WORK" not in os.environ
_WORK = Path(os.environ.get("VTOL_BENCH_WORK") or tempfile.mkdtemp(prefix="vtol-bench-"))


def _credential():
    path = _WORK / "zenoh.credential"
    if not path.exists():
        make_credential(path)
    from controller.transport.access import load_credential

    return load_credential(path)


def _certificates() -> dict:
    """A CA, a server and a client certificate for 127.0.0.1 (openssl), made once per run."""
    ca = _WORK / "ca.pem"
    if not ca.exists():
        if shutil.which("openssl") is None:
            raise RuntimeError("the TLS variant needs the openssl command")

        def run(*args):
            subprocess.run(["openssl", *args], check=True, capture_output=True, cwd=_WORK)

        ec = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:P-256", "-nodes"]
        run("req", "-x509", *ec, "-keyout", "ca.key", "-out", "ca.pem", "-days", "1", "-subj", "/CN=vtol-bench-ca")
        (_WORK / "san.ext").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\n")
        for name in ("server", "client"):
            run("req", *ec, "-keyout", f"{name}.key", "-out", f"{name}.csr", "-subj", f"/CN={name}")
            run("x509", "-req", "-in", f"{name}.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial",
                "-out", f"{name}.pem", "-days", "1", "-extfile", "san.ext")
    w = _WORK
    return {"root_ca_certificate": str(w / "ca.pem"), "listen_private_key": str(w / "server.key"),
            "listen_certificate": str(w / "server.pem"), "enable_mtls": True,
            "connect_private_key": str(w / "client.key"), "connect_certificate": str(w / "client.pem"),
            "verify_name_on_connect": False}


def bus(auth: str, role: str, listen=(), connect=(), lowlatency: bool = True) -> BusConfig:
    """The session of ``role`` with authentication ``auth`` (one of :data:`AUTHS`)."""
    if auth == "none":
        return BusConfig(listen=tuple(listen), connect=tuple(connect), lowlatency=lowlatency)
    cfg = BusConfig(listen=tuple(listen), connect=tuple(connect), lowlatency=lowlatency,
                    auth=ZenohAuth(_credential(), role))
    if auth == "usrpwd":
        return cfg
    d = cfg.to_dict()
    if auth == "tls":
        d = BusConfig(lowlatency=lowlatency).to_dict()
        d["transport"]["link"]["tls"] = _certificates()
    else:
        d.pop("access_control")
    path = _WORK / f"{auth}-{role}-{os.getpid()}-{free_tcp_port()}.json5"
    path.write_text(json.dumps(d))
    return BusConfig(listen=tuple(listen), connect=tuple(connect), config_file=str(path))


def bus_args(cfg: BusConfig) -> list[str]:
    """Command-line arguments of a process with session ``cfg`` (its endpoints and its authentication)."""
    out: list[str] = []
    for e in cfg.listen:
        out += ["--listen", e]
    for e in cfg.connect:
        out += ["--connect", e]
    if cfg.config_file:
        return out + ["--zenoh-config", cfg.config_file]
    return out + ["--zenoh-credential", str(cfg.auth.credential.path) if cfg.auth else "none"]


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env["VTOL_BENCH_WORK"] = str(_WORK)
    return env


def _stop(*children) -> None:
    for c in children:
        if c is not None and c.poll() is None:
            c.kill()
        if c is not None:
            c.wait()


# ----------------------------------------------------------------------
# children
# ----------------------------------------------------------------------
def echo_main(endpoint: str, lowlatency: bool, busy_us: float = 0.0, auth: str = "usrpwd",
              cpu: int | None = None) -> None:
    """Child of the raw round trip: answer every state-sized sample with a command-sized one.

    ``busy_us``: spin that long before answering (stands for the controller's compute); ``cpu``: pinned
    there after the session is open, as the controller is.
    """
    import zenoh

    from controller.transport.affinity import pin

    s = open_session(bus(auth, "controller", connect=(endpoint,), lowlatency=lowlatency))
    pin(cpu)
    pub = s.declare_publisher("bench/command", express=True)
    sub = s.declare_subscriber("bench/state", zenoh.handlers.FifoChannel(256))
    reply = bytes(COMMAND_BYTES)
    recv, put, clock = sub.recv, pub.put, time.perf_counter
    busy = busy_us * 1e-6
    while True:
        recv()
        if busy:
            end = clock() + busy
            while clock() < end:
                pass
        put(reply)


def state_listener_main(endpoint: str) -> None:
    """Child standing in for the MAVLink adapter: subscribes to every state, does nothing with it."""
    s = open_session(bus("usrpwd", "link", connect=(endpoint,)))
    s.declare_subscriber(KEYS.state, lambda sample: None)
    token = s.liveliness().declare_token(KEYS.alive("link"))  # noqa: F841 (kept alive)
    while True:
        time.sleep(1.0)


def pin_here(core: int) -> None:
    """This (the simulator side's) thread on ``core``, zenoh's runtime threads started first and left free,
    as ``python -m sitl --cpu`` does (:mod:`controller.transport.affinity`)."""
    open_session(BusConfig()).close()  # zenoh's runtime threads exist from the first session on, per process
    os.sched_setaffinity(0, {core})


def free_zenoh_threads(pid: int) -> None:
    """Let process ``pid``'s zenoh runtime threads (every thread not named ``python``) run on any core."""
    for tid in os.listdir(f"/proc/{pid}/task"):
        if Path(f"/proc/{pid}/task/{tid}/comm").read_text().strip() != "python":
            os.sched_setaffinity(int(tid), set(range(os.cpu_count() or 1)))


# ----------------------------------------------------------------------
# the measurements
# ----------------------------------------------------------------------
class RawPinger:
    """A zenoh session and an echo child: ``round_trips(n)`` -> mean seconds."""

    def __init__(self, lowlatency: bool = True, transport: str = "unix", busy_us: float = 0.0,
                 auth: str = "usrpwd") -> None:
        import zenoh

        if auth == "tls":
            self.ep = f"tls/127.0.0.1:{free_tcp_port()}"
        elif transport == "tcp":
            self.ep = tcp_endpoint(free_tcp_port())
        else:
            self.ep = f"unixsock-stream//tmp/vtol-bench-{os.getpid()}-{free_tcp_port()}.sock"
        self.s = open_session(bus(auth, "sim", listen=(self.ep,), lowlatency=lowlatency))
        args = [sys.executable, __file__, "--echo", self.ep, "--busy-us", str(busy_us), "--auth", auth]
        args += ["--echo-cpu", "1"] if PIN else []  # same placement as the lockstep pair
        args += [] if lowlatency else ["--no-lowlatency"]
        self.child = subprocess.Popen(args, env=_env())
        self.pub = self.s.declare_publisher("bench/state", express=True)
        self.sub = self.s.declare_subscriber("bench/command", zenoh.handlers.FifoChannel(256))
        self.payload = bytes(STATE_BYTES)
        # until both directions are matched a sample can be lost: re-send until one is answered
        deadline = time.monotonic() + 60.0
        answered = False
        while not answered:
            if time.monotonic() > deadline:
                raise RuntimeError("echo process does not answer")
            self.pub.put(self.payload)
            t_sent = time.monotonic()
            while time.monotonic() - t_sent < 0.05:
                if self.sub.try_recv() is not None:
                    answered = True
                    break
                time.sleep(0.0005)
        time.sleep(0.05)
        while self.sub.try_recv() is not None:
            pass
        self.samples: list[float] = []

    def round_trips(self, n: int) -> float:
        put, recv, clock = self.pub.put, self.sub.recv, time.perf_counter
        payload = self.payload
        out = self.samples
        t0 = clock()
        for _ in range(n):
            a = clock()
            put(payload)
            recv()
            out.append(clock() - a)
        return (clock() - t0) / n

    def close(self) -> None:
        _stop(self.child)
        self.s.close()
        if self.ep.startswith("unixsock"):
            Path(self.ep.split("//", 1)[1]).unlink(missing_ok=True)


def _scenario():
    from controller.scenario import load_scenario

    return load_scenario("paper")


def _pilot(kind: str, sc):
    from controller.autopilot.pilot import TrackPilot
    from controller.scenario import make_controller, make_trajectory

    ctl = make_controller(sc, "wang_su_repaired", 1)
    if kind == "track":
        return TrackPilot(ctl, make_trajectory(sc))
    from controller.autopilot.manager import Autopilot

    pilot = Autopilot(ctl, sc.nominal(1))
    pilot.track(make_trajectory(sc))
    return pilot


class InProcess:
    """``sitl.runtime.inprocess.fly_in_process`` from the scenario's start: ``steps(n)`` -> seconds per step."""

    def __init__(self) -> None:
        self.sc = _scenario()
        self.steps(100)  # warm

    def steps(self, n: int) -> float:
        from controller.scenario import make_controller, make_trajectory
        from sitl.runtime.inprocess import fly_in_process
        from sitl.physics.factory import build_plant

        sc = self.sc
        log = fly_in_process(build_plant(sc), make_controller(sc, "wang_su_repaired", 1), make_trajectory(sc), n * CONTROL_DT,
                  CONTROL_DT)
        return log.wall_time / n


class InMemory:
    """The lockstep with an in-process peer (``controller.transport.node.ControlLoop``): ``steps(n)`` -> s/step."""

    def __init__(self, pilot: str = "autopilot") -> None:
        from controller.transport.node import ControlLoop
        from sitl.runtime.lockstep import InMemoryPeer, Lockstep, LockstepConfig
        from sitl.physics.factory import build_plant

        sc = _scenario()
        loop = ControlLoop(_pilot(pilot, sc))

        def respond(payload: bytes) -> bytes | None:  # what the node does per state, serially
            reply = loop.on_state(payload)
            loop.prepare()
            return reply

        self.ls = Lockstep(build_plant(sc), InMemoryPeer(respond), LockstepConfig(control_dt=CONTROL_DT))
        self.steps(200)

    def steps(self, n: int) -> float:
        w = time.perf_counter()
        self.ls.run(steps=n)
        return (time.perf_counter() - w) / n


class TwoProcess:
    """``SimServer`` here, ``python -m controller`` in a child: ``steps(n)`` -> s/step."""

    def __init__(self, pilot: str = "autopilot", receive: str = "recv", controller_receive: str = "recv",
                 listener: bool = False, lowlatency: bool = True, spin_us: float = 1000.0,
                 local_socket: bool = True, controller_args: tuple[str, ...] = (), auth: str = "usrpwd",
                 sensors: bool = False, controller_cmd: tuple[str, ...] = (sys.executable, "-m", "controller")) -> None:
        from sitl.runtime.lockstep import LockstepConfig
        from sitl.physics.factory import build_plant
        from sitl.runtime.node import SimServer

        sc = _scenario()
        topo = Topology.free(local_socket=local_socket)
        sim_cfg, ctl_cfg = topo.sim(), topo.controller()
        if auth == "tls":  # TLS runs over TCP only: no unix socket
            sim_ep = f"tls/127.0.0.1:{topo.sim_port}"
            sim_cfg = BusConfig(listen=(sim_ep,))
            ctl_cfg = BusConfig(listen=(f"tls/127.0.0.1:{topo.controller_port}",), connect=(sim_ep,))
        ctl = bus(auth, "controller", ctl_cfg.listen, ctl_cfg.connect)
        args = [*controller_cmd, "--scenario", "paper", "--pilot", pilot, "-q",
                "--vehicle", KEYS.vehicle, "--receive", controller_receive, *bus_args(ctl)]
        if not lowlatency:
            args.append("--zenoh-no-lowlatency")
        args += ["--spin-us", str(spin_us), *controller_args]
        plant = build_plant(sc)
        if sensors:  # PX4's SITL sensors in the simulator, the EKF in the controller
            from sitl.physics.world import World
            from sitl.sensors.suite import SensorConfig

            plant = World(plant, sensors=SensorConfig(), seed=0)
            args += ["--estimator", "ekf"]
        if PIN:
            args += ["--cpu", "1"]  # this process (the simulator side) is on core 0
        self.children = [subprocess.Popen(args, env=_env(), stderr=subprocess.DEVNULL)]
        if listener:
            self.children.append(subprocess.Popen([sys.executable, __file__, "--listen-state", topo.sim_endpoint],
                                                  env=_env(), stderr=subprocess.DEVNULL))
        self.session = open_session(bus(auth, "sim", sim_cfg.listen, lowlatency=lowlatency))
        self.srv = SimServer(self.session, KEYS, plant, LockstepConfig(control_dt=CONTROL_DT, speed=0),
                             receive=receive, quiet=True, spin=spin_us * 1e-6)
        if not self.srv.peer.controller.wait(60.0):
            self.close()
            raise RuntimeError("controller process did not come up")
        if listener and not LivelinessWatch(self.session, KEYS.alive("link")).wait(60.0):
            self.close()
            raise RuntimeError("state listener did not come up")
        self.steps(200)

    def steps(self, n: int) -> float:
        w = time.perf_counter()
        done = self.srv.lockstep.run(steps=n)
        if done != n:
            raise RuntimeError("lockstep stopped")
        return (time.perf_counter() - w) / n

    def close(self) -> None:
        try:
            self.srv.close()
        except Exception:
            pass
        _stop(*self.children)
        self.session.close()


def pair(make_base, make_alt, fn: str, n: int, chunks: int) -> dict:
    """Median seconds of ``fn(n)`` (a method name) of a fresh default and a variant, interleaved; both closed.

    Also ``"ratios"``: variant / default, chunk by chunk (the two run back to back, so load hits both).
    """
    base = alt = None
    try:
        base, alt = make_base(), make_alt()
        raw = interleaved({"base": getattr(base, fn), "alt": getattr(alt, fn)}, {"base": n, "alt": n}, chunks,
                          medians=False)
    finally:
        for x in (base, alt):
            if x is not None:
                x.close()
    out = {k: statistics.median(v) for k, v in raw.items()}
    out["ratios"] = sorted(x / y for x, y in zip(raw["alt"], raw["base"]))
    return out


def interleaved(subjects: dict, n_of: dict, chunks: int, medians: bool = True) -> dict:
    """Median over ``chunks`` of each subject's chunk mean (seconds per step / round trip); the lists if not
    ``medians``."""
    out = {k: [] for k in subjects}
    for _ in range(chunks):
        for k, fn in subjects.items():
            out[k].append(fn(n_of[k]))
    return {k: statistics.median(v) for k, v in out.items()} if medians else out


# ----------------------------------------------------------------------
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--chunks", type=int, default=10, help="interleaved chunks per measurement")
    ap.add_argument("--steps", type=int, default=1000, help="control periods per lockstep chunk (2 ms each)")
    ap.add_argument("--raw", type=int, default=1000, help="raw round trips per chunk")
    ap.add_argument("--variants", action="store_true", help="also the alternatives measured to pick the defaults")
    ap.add_argument("--auth-variants", nargs="?", const="none,usrpwd-noacl,tls", default=None, metavar="LIST",
                    help="only the authentication variants against the default (user/password + access control): "
                         "none, usrpwd-noacl, tls (default all three)")
    ap.add_argument("--two-only", action="store_true",
                    help="only the two-process lockstep (us per step), for timing whole runs against one another")
    ap.add_argument("--auth", default="usrpwd", choices=AUTHS,
                    help="with --two-only: the zenoh authentication (default usrpwd: user/password + access control)")
    ap.add_argument("--sensors", action="store_true",
                    help="also the lockstep with simulated sensors and the EKF, against the default")
    ap.add_argument("--no-pin", action="store_true",
                    help="do not pin the simulator side to core 0 and the controller to core 1")
    ap.add_argument("--free-zenoh-threads", action="store_true",
                    help="with --two-only: every zenoh thread of both processes set free to run on every core")
    ap.add_argument("--echo", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--listen-state", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--no-lowlatency", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--busy-us", type=float, default=0.0, help=argparse.SUPPRESS)
    ap.add_argument("--echo-cpu", type=int, default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.echo:
        echo_main(a.echo, not a.no_lowlatency, a.busy_us, a.auth, a.echo_cpu)
        return
    if a.listen_state:
        state_listener_main(a.listen_state)
        return
    global PIN
    PIN = not a.no_pin and len(os.sched_getaffinity(0)) >= 2
    if PIN:
        pin_here(0)

    if a.auth_variants:
        auth_variants(a)
        return
    if a.two_only:
        two = TwoProcess(auth=a.auth)
        if a.free_zenoh_threads:
            for pid in (os.getpid(), two.children[0].pid):
                free_zenoh_threads(pid)
        try:
            t = statistics.median(two.steps(a.steps) for _ in range(a.chunks))
        finally:
            two.close()
        print(f"two-process lockstep over zenoh ({a.auth}): {t * 1e6:.1f} us/step "
              f"(median of {a.chunks} x {a.steps} steps)")
        return

    print(f"vtol-sitl lockstep benchmark: paper scenario, 1 kHz RK4 plant, 500 Hz control, Wang-Su (repaired) "
          f"in controller.autopilot.manager.Autopilot (Mode.TRACK); medians of {a.chunks} interleaved chunks of "
          f"{a.steps} steps / {a.raw} round trips; {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}, "
          f"{'pinned: simulator side core 0, controller and echo core 1' if PIN else 'not pinned'}")
    raw = two = None
    try:
        fly_ = InProcess()
        mem = InMemory()
        raw = RawPinger()
        two = TwoProcess()
        m = interleaved({"fly": fly_.steps, "mem": mem.steps, "raw": raw.round_trips, "two": two.steps},
                        {"fly": a.steps, "mem": a.steps, "raw": a.raw, "two": a.steps}, a.chunks)
        rs = sorted(raw.samples)
        raw_med, raw_p99 = rs[len(rs) // 2], rs[int(0.99 * len(rs))]
    finally:
        for x in (raw, two):
            if x is not None:
                x.close()
    f, mm, r, t = m["fly"], m["mem"], m["raw"], m["two"]
    print(f"  in-process (sitl.runtime.inprocess.fly_in_process)      : {CONTROL_DT / f:6.1f}x real time  {f * 1e6:7.1f} us/step")
    print(f"  in-memory lockstep (no transport)    : {CONTROL_DT / mm:6.1f}x real time  {mm * 1e6:7.1f} us/step")
    print(f"  raw zenoh round trip, 2 processes    : mean {r * 1e6:6.1f} us  (all samples: median {raw_med * 1e6:6.1f} us,"
          f" p99 {raw_p99 * 1e6:6.1f} us; {STATE_BYTES} B out, {COMMAND_BYTES} B back)")
    print(f"  two-process lockstep over zenoh      : {CONTROL_DT / t:6.1f}x real time  {t * 1e6:7.1f} us/step"
          f"   (target >= 10x)")
    overhead = t - mm
    print(f"  per-step transport overhead          : {overhead * 1e6:7.1f} us = two-process step - in-memory step")
    print(f"  ratio transport overhead / raw RTT   : {overhead / r:5.2f}   (target <= 1.5)")
    print(f"  ratio two-process step / raw RTT     : {t / r:5.2f}")
    print(f"  ratio in-process RTF / two-process   : {t / f:5.2f}")
    if not (a.variants or a.sensors):
        return

    print("variants (each against a fresh baseline of the default, interleaved):")

    def versus(label, make, n):
        mv = pair(TwoProcess, make, "steps", n, max(3, a.chunks // 2))
        print(f"  {label:36s} : {CONTROL_DT / mv['alt']:6.1f}x real time  {mv['alt'] * 1e6:7.1f} us/step"
              f"   (default here: {mv['base'] * 1e6:6.1f} us/step)")

    if a.sensors:
        versus("sensors + EKF (--sensors, --estimator ekf)", lambda: TwoProcess(sensors=True), a.steps)
    if not a.variants:
        return
    versus("controller to simulator over tcp", lambda: TwoProcess(local_socket=False), a.steps)
    versus("controller --pilot track", lambda: TwoProcess(pilot="track"), a.steps)
    versus("controller receive: callback thread", lambda: TwoProcess(controller_receive="callback"), a.steps)
    versus("controller receive: network thread", lambda: TwoProcess(controller_receive="direct"), a.steps)
    versus("sim receive: callback + queue", lambda: TwoProcess(receive="queue"), a.steps)
    versus("no polling: always block (--spin-us 0)", lambda: TwoProcess(spin_us=0.0), a.steps)
    versus("lowlatency off (both processes)", lambda: TwoProcess(lowlatency=False), a.steps)
    versus("+ a 3rd process subscribed to state", lambda: TwoProcess(listener=True), a.steps)
    for label, kw in (("raw, lowlatency off", dict(lowlatency=False)), ("raw, tcp loopback", dict(transport="tcp")),
                      ("raw, echo spins 60 us before replying", dict(busy_us=60.0))):
        mv = pair(RawPinger, lambda: RawPinger(**kw), "round_trips", a.raw, max(3, a.chunks // 2))
        print(f"  {label:36s} : mean {mv['alt'] * 1e6:6.1f} us   (default here: {mv['base'] * 1e6:6.1f} us)")


def auth_variants(a) -> None:
    """Each authentication variant interleaved against the default (user/password + access control)."""
    print(f"authentication variants, each interleaved with the default (user/password + access-control list); "
          f"medians of {a.chunks} chunks; load {os.getloadavg()[0]:.2f}")
    labels = {"none": "no authentication", "usrpwd-noacl": "user/password, no access control",
              "tls": "TLS, client + server certificates (tcp)"}
    for auth in a.auth_variants.split(","):
        if auth not in labels:
            raise SystemExit(f"--auth-variants: {auth!r} is not one of {', '.join(labels)}")
        for what, cls, fn, n in (("raw round trip", RawPinger, "round_trips", a.raw),
                                 ("two-process step", TwoProcess, "steps", a.steps)):
            mv = pair(cls, lambda: cls(auth=auth), fn, n, a.chunks)  # noqa: B023 (called at once)
            q = statistics.quantiles(mv["ratios"], n=4) if len(mv["ratios"]) > 1 else [mv["ratios"][0]] * 3
            print(f"  {labels[auth]:42s} {what:16s}: {mv['alt'] * 1e6:6.1f} us   (default here: "
                  f"{mv['base'] * 1e6:6.1f} us); default / variant, chunk by chunk: median {1 / q[1]:.3f}, "
                  f"quartiles {1 / q[2]:.3f}-{1 / q[0]:.3f}, range {1 / mv['ratios'][-1]:.3f}-{1 / mv['ratios'][0]:.3f}")


if __name__ == "__main__":
    try:
        main()
    finally:
        if _OWN_WORK:
            shutil.rmtree(_WORK, ignore_errors=True)
