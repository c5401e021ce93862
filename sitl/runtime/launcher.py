"""Start, watch and stop the three processes of a simulated vehicle; ``vtol-sitl up``.

A vehicle is three processes talking over zenoh (:mod:`controller.transport.bus`):
``python -m sitl`` (simulator), ``python -m controller`` (controller) and
``python -m link`` (MAVLink adapter). :class:`Stack` starts them for one or
more vehicles, each with its own zenoh ports (:meth:`controller.transport.bus.Topology.free`),
vehicle id, MAVLink system id and UDP port; waits until each is ready (the
simulator's and controller's zenoh liveliness tokens, then a HEARTBEAT of the
adapter on a probe socket saying STANDBY, i.e. the adapter hears both); watches them; and stops them all, the adapter
first, with SIGTERM then SIGKILL after a grace period. Each child runs in its
own session so a Ctrl-C in the terminal reaches only the launcher, which then
stops the children in order. Output of each child goes to a log file whose
last lines are quoted when it dies.

Zenoh is authenticated (:mod:`controller.transport.access`): the stack makes
a credential per run, ``zenoh.credential`` (0600) in the run's folder, or
uses the one of ``state_dir`` (``--state-dir``: kept across runs, with the
adapters' signing clocks), and hands its path to the three processes of every
vehicle with ``--zenoh-credential``; its own session (the readiness watch,
the clock of a paused stack) joins as ``operator``, which may query the
clock, the controller's status and the record flush and put nothing.

``vtol-sitl up`` (:func:`main`) runs the stack in real time and prints how to
connect QGroundControl, MAVProxy and MAVSDK.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from controller.transport.ports import free_udp_port, udp_port_free

__all__ = [
    "LaunchError",
    "ManagedProcess",
    "VehiclePorts",
    "Stack",
    "child_env",
    "main",
    "add_flight_environment_arguments",
    "flight_environment_args",
]

GCS_PORT = 14550  # QGroundControl's (and MAVProxy's usual) listening port
MAVSDK_PORT = 14540  # MAVSDK's usual udpin port (vehicle i: 14540 + i)
VEHICLE_PORT_BASE = 14580  # the adapter of vehicle i binds 14580 + i: a GCS may connect there (udpout)
STOP_GRACE_S = 5.0  # s from SIGTERM to SIGKILL
LOOPBACK = "127.0.0.1"
ROLES = ("sim", "controller", "link")


class LaunchError(RuntimeError):
    """A process would not start, was not ready in time, or died (one line for the user)."""


# --------------------------------------------------------------------------
# One child process
# --------------------------------------------------------------------------
def child_env(extra: dict | None = None) -> dict:
    """This environment for a child: this checkout first on PYTHONPATH, unbuffered output."""
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.setdefault("PYTHONUNBUFFERED", "1")
    env.update(extra or {})
    return env


def _die_with_parent() -> None:
    """In the child before exec (Linux): SIGTERM when the launcher dies, even by SIGKILL."""
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
        except Exception:
            pass


class ManagedProcess:
    """A child process with its output in a log file, stopped by SIGTERM then SIGKILL."""

    def __init__(self, name: str, argv: list[str], log_path: Path, env: dict | None = None,
                 cwd: str | None = None) -> None:
        self.name = name
        self.argv = list(argv)
        self.log_path = Path(log_path)
        self.env = env
        self.cwd = cwd
        self.proc: subprocess.Popen | None = None
        self.stopping = False

    def start(self) -> None:
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        log = open(self.log_path, "wb")
        try:
            self.proc = subprocess.Popen(
                self.argv, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                env=self.env, cwd=self.cwd, start_new_session=True, preexec_fn=_die_with_parent,
            )
        except OSError as exc:
            raise LaunchError(f"cannot start {self.name} ({self.argv[0]}): {exc.strerror or exc}") from exc
        finally:
            log.close()

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc is not None else None

    @property
    def returncode(self) -> int | None:
        return None if self.proc is None else self.proc.poll()

    @property
    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def tail(self, lines: int = 8) -> list[str]:
        """The last ``lines`` non-empty lines of its output."""
        try:
            text = self.log_path.read_bytes()[-16384:].decode("utf-8", "replace")
        except OSError:
            return []
        return [ln for ln in text.splitlines() if ln.strip()][-lines:]

    def why(self) -> str:
        """One line: how it ended and the last thing it said."""
        rc = self.returncode
        if rc is None:
            how = "is running"
        elif rc < 0:
            try:
                how = f"was killed by {signal.Signals(-rc).name}"
            except ValueError:
                how = f"was killed by signal {-rc}"
        else:
            how = f"exited with status {rc}"
        last = self.tail(1)
        said = f": {last[-1].strip()}" if last else ""
        return f"{self.name} (pid {self.pid}) {how}{said}"

    def signal(self, sig: int) -> None:
        if self.alive:
            try:
                os.kill(self.proc.pid, sig)  # this child only, by its pid
            except ProcessLookupError:
                pass

    def stop(self, grace: float = STOP_GRACE_S) -> int | None:
        """SIGTERM, wait up to ``grace`` s, then SIGKILL; returns the exit status."""
        if self.proc is None:
            return None
        self.stopping = True
        if self.alive:
            self.signal(signal.SIGTERM)
            try:
                self.proc.wait(grace)
            except subprocess.TimeoutExpired:
                self.signal(signal.SIGKILL)
                self.proc.wait(5.0)
        return self.proc.returncode


# --------------------------------------------------------------------------
# A stack of vehicles
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class VehiclePorts:
    """Identity and ports of vehicle ``index`` (0-based) in a stack."""

    index: int
    vehicle: str  # zenoh key chunk, vtol/<vehicle>/
    sysid: int  # MAVLink system id
    sim_port: int  # zenoh TCP, the simulator listens
    controller_port: int  # zenoh TCP, the controller listens
    mavlink_port: int  # UDP the adapter binds; a ground station may send there (udpout)
    gcs_port: int  # UDP the adapter sends to (QGroundControl / MAVProxy listen there)
    mavsdk_port: int | None = None  # UDP the adapter also sends to, for MAVSDK (udpin)
    probe_port: int = 0  # UDP the launcher listens on to see the adapter's HEARTBEAT


@dataclass
class StackOptions:
    """How to run a stack (defaults: one vehicle, real time, no recording)."""

    vehicles: int = 1
    speed: float = 1.0  # 1 = real time, 0 = as fast as lockstep allows
    home: str | None = None  # "lat,lon,alt" given to the adapter
    gcs_port: int = GCS_PORT  # where every adapter sends (a GCS listens)
    mavsdk: bool = True  # also send to 14540 + i for MAVSDK
    fixed_vehicle_ports: bool = True  # 14580 + i when free (else any free port)
    log_dir: Path | None = None  # default: a fresh temporary folder
    record: Path | None = None  # simulator record of every control period (vehicle 1 only; .csv: CSV, else Parquet)
    controller_record: Path | None = None  # the controller's record of every control period (vehicle 1 only)
    tlog: Path | None = None  # adapter tlog (vehicle 1; others get -<n> before the suffix)
    state_dir: Path | None = None  # kept across runs: zenoh credential, signing clocks (None: a credential per run)
    signing_key: Path | None = None  # MAVLink 2 signing key file for every adapter
    paused: bool = False  # simulators start with the clock standing (run by clock requests, Keys.clock)
    seed: int | None = None  # the simulators' --seed (None: theirs, 0)
    key_prefix: str = ""  # zenoh key chunk of vehicle i: <key_prefix><i + 1> (a prefix of its own: no crosstalk)
    mavlink_port: int | None = None  # UDP the adapter of vehicle 1 binds (None: 14580 + i or any free port)
    mavsdk_port: int | None = None  # UDP vehicle 1 also sends to for MAVSDK (None: 14540 + i, or free if not fixed)
    lease_ms: int | None = None  # zenoh link lease of the launcher's own session (None: the default)
    sim_args: list[str] = field(default_factory=list)
    controller_args: list[str] = field(default_factory=list)
    link_args: list[str] = field(default_factory=list)
    python: str = sys.executable
    ready_timeout: float = 90.0  # s: numba compiles on a fresh machine


def _suffixed(path: Path, index: int) -> Path:
    return path if index == 0 else path.with_name(f"{path.stem}-{index + 1}{path.suffix}")


class Stack:
    """Simulator, controller and MAVLink adapter for each of ``options.vehicles`` vehicles."""

    def __init__(self, options: StackOptions = StackOptions()) -> None:
        from controller.transport.bus import Topology

        self.options = options
        if options.vehicles < 1 or options.vehicles > 50:
            raise LaunchError(f"--vehicles {options.vehicles}: between 1 and 50")
        self.log_dir = Path(options.log_dir or tempfile.mkdtemp(prefix="vtol-sitl-"))
        self.log_dir.mkdir(parents=True, exist_ok=True)
        from controller.transport.access import CREDENTIAL_FILE, ensure_credential, make_credential
        from controller.transport.statedir import private_dir

        if options.state_dir is not None:
            self.credential = ensure_credential(private_dir(options.state_dir) / CREDENTIAL_FILE)
        else:
            path = self.log_dir / CREDENTIAL_FILE
            path.unlink(missing_ok=True)  # a folder given with --logs again: a new credential every run
            self.credential = make_credential(path)
        self.ports: list[VehiclePorts] = []
        self.processes: list[ManagedProcess] = []
        self._probes: list[socket.socket] = []
        self._session = None
        self._watches: list = []
        used: set[int] = {options.gcs_port}
        for i in range(options.vehicles):
            topo = Topology.free()
            while topo.sim_port in used or topo.controller_port in used:
                topo = Topology.free()
            used |= {topo.sim_port, topo.controller_port}
            mport = VEHICLE_PORT_BASE + i
            if i == 0 and options.mavlink_port is not None:
                mport = options.mavlink_port
            elif not (options.fixed_vehicle_ports and mport not in used and udp_port_free(mport)):
                mport = free_udp_port(avoid=used)
            used.add(mport)
            sdk = None
            if options.mavsdk:
                if i == 0 and options.mavsdk_port is not None:
                    sdk = options.mavsdk_port
                elif options.fixed_vehicle_ports:
                    sdk = MAVSDK_PORT + i
                else:
                    sdk = free_udp_port(avoid=used)
                used.add(sdk)
            probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            probe.bind((LOOPBACK, 0))
            probe.setblocking(False)
            self._probes.append(probe)
            self.ports.append(VehiclePorts(
                index=i, vehicle=f"{options.key_prefix}{i + 1}", sysid=i + 1, sim_port=topo.sim_port,
                controller_port=topo.controller_port, mavlink_port=mport, gcs_port=options.gcs_port,
                mavsdk_port=sdk,
                probe_port=probe.getsockname()[1],
            ))

    # ------------------------------------------------------------ arguments
    def argv(self, role: str, p: VehiclePorts) -> list[str]:
        """The command line of ``role`` for vehicle ``p``."""
        from controller.transport.bus import Topology

        o = self.options
        topo = Topology(p.sim_port, p.controller_port)
        py = [o.python, "-m"]
        auth = ["--zenoh-credential", str(self.credential.path)]
        home = ["--home", o.home] if o.home else []  # the sensors' and the EKF's home, as the adapter's
        if role == "sim":
            args = py + ["sitl", "--vehicle", p.vehicle, "--speed", f"{o.speed:g}", *topo.args("sim"), *auth, *home]
            if o.record is not None and p.index == 0:
                args += ["--record", str(o.record)]
            if o.paused:
                args += ["--paused"]
            if o.seed is not None and "--seed" not in o.sim_args:
                args += ["--seed", str(int(o.seed))]
            return args + self._cpu(0) + list(o.sim_args)
        if role == "controller":
            rec = ["--record", str(o.controller_record)] if o.controller_record is not None and p.index == 0 else []
            return py + ["controller", "--vehicle", p.vehicle, *topo.args("controller"), *auth, *self._cpu(1), *rec, *home,
                         *o.controller_args]
        if role == "link":
            args = py + ["link", "--vehicle", p.vehicle, "--sysid", str(p.sysid), *topo.args("link"), *auth,
                         "--mavlink", f"udpout:{LOOPBACK}:{p.gcs_port}", "--bind-port", str(p.mavlink_port),
                         "--out", f"{LOOPBACK}:{p.probe_port}"]
            if o.state_dir is not None:
                args += ["--state-dir", str(o.state_dir)]
            if o.signing_key is not None:
                args += ["--signing-key", str(o.signing_key)]
            if p.mavsdk_port is not None:
                args += ["--out", f"{LOOPBACK}:{p.mavsdk_port}"]
            if o.home:
                args += ["--home", o.home]
            if o.tlog is not None:
                args += ["--tlog", str(_suffixed(Path(o.tlog), p.index))]
            return args + list(o.link_args)
        raise ValueError(role)

    def _cpu(self, core: int) -> list[str]:
        """One lockstep pair running flat out: simulator and controller on their own cores."""
        o = self.options
        if o.speed == 0 and o.vehicles == 1 and (os.cpu_count() or 1) >= 2:
            return ["--cpu", str(core)]
        return []

    def name(self, role: str, p: VehiclePorts) -> str:
        return role if self.options.vehicles == 1 else f"{role} {p.vehicle}"

    # ------------------------------------------------------------ lifecycle
    def start(self) -> None:
        """Start every process and wait until all are ready (raises :class:`LaunchError`)."""
        from controller.transport.access import ZenohAuth
        from controller.transport.bus import BusConfig, LivelinessWatch, open_session, tcp_endpoint
        from controller.transport.keys import Keys

        env = child_env()
        connect = []
        for p in self.ports:
            connect += [tcp_endpoint(p.sim_port), tcp_endpoint(p.controller_port)]
        lease = {} if self.options.lease_ms is None else {"lease_ms": int(self.options.lease_ms)}
        self._session = open_session(BusConfig(connect=tuple(connect), auth=ZenohAuth(self.credential, "operator"), **lease))
        for p in self.ports:
            keys = Keys(p.vehicle)
            self._watches.append((p, LivelinessWatch(self._session, keys.alive("sim")),
                                  LivelinessWatch(self._session, keys.alive("controller"))))
        try:
            for p in self.ports:
                for role in ROLES:
                    mp = ManagedProcess(self.name(role, p), self.argv(role, p),
                                        self.log_dir / f"{role}-{p.vehicle}.log", env=env)
                    mp.start()
                    self.processes.append(mp)
            self.wait_ready(self.options.ready_timeout)
        except BaseException:
            self.stop()
            raise

    def wait_ready(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        pending = {(p.vehicle, role) for p in self.ports for role in ROLES}
        while pending:
            dead = self.dead()
            if dead is not None:
                raise LaunchError(f"{dead.why()} (log: {dead.log_path})")
            for p, sim, ctl in self._watches:
                if sim.present:
                    pending.discard((p.vehicle, "sim"))
                if ctl.present:
                    pending.discard((p.vehicle, "controller"))
                if (p.vehicle, "link") in pending and self._heartbeat(p):
                    pending.discard((p.vehicle, "link"))
            if not pending:
                break
            if time.monotonic() > deadline:
                names = ", ".join(sorted(f"{r} {v}" if len(self.ports) > 1 else r for v, r in pending))
                raise LaunchError(f"not ready after {timeout:g} s: {names} (logs in {self.log_dir})")
            time.sleep(0.05)

    def _heartbeat(self, p: VehiclePorts) -> bool:
        from pymavlink.dialects.v20 import common as mavlink

        sock = self._probes[p.index]
        parser = mavlink.MAVLink(None)
        parser.robust_parsing = True
        while True:
            try:
                data = sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                return False
            except OSError:
                return False
            try:
                msgs = parser.parse_buffer(data) or []
            except Exception:
                msgs = []
            # STANDBY/ACTIVE: the adapter hears both the simulator and the controller.
            ready = (mavlink.MAV_STATE_STANDBY, mavlink.MAV_STATE_ACTIVE)
            if any(m.get_type() == "HEARTBEAT" and m.get_srcSystem() == p.sysid and m.system_status in ready
                   for m in msgs):
                return True

    def dead(self) -> ManagedProcess | None:
        """The first process that ended without being asked to, or None."""
        for mp in self.processes:
            if not mp.stopping and mp.proc is not None and mp.proc.poll() is not None:
                return mp
        return None

    def watch(self, poll: float = 0.2, until=None) -> ManagedProcess | None:
        """Block until a process dies (returned) or ``until()`` is true (None)."""
        while True:
            dead = self.dead()
            if dead is not None:
                return dead
            if until is not None and until():
                return None
            time.sleep(poll)

    def stop(self, grace: float = STOP_GRACE_S) -> list[tuple[str, int | None]]:
        """Stop every process: adapters first, then controllers, then simulators."""
        order = {"link": 0, "controller": 1, "sim": 2}
        results = []
        for mp in sorted(self.processes, key=lambda m: order[m.name.split()[0]]):
            mp.stopping = True
        for mp in sorted(self.processes, key=lambda m: order[m.name.split()[0]]):
            results.append((mp.name, mp.stop(grace)))
        for _, sim, ctl in self._watches:
            sim.close()
            ctl.close()
        self._watches.clear()
        if self._session is not None:
            try:
                self._session.close()
            except Exception:
                pass
            self._session = None
        for s in self._probes:
            s.close()
        self._probes.clear()
        return results

    @property
    def session(self):
        """The launcher's zenoh session (connected to every simulator and controller), once started."""
        return self._session

    def __enter__(self) -> "Stack":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    # ------------------------------------------------------------ for people
    def connection_text(self) -> str:
        """How to connect ground stations, with the exact strings."""
        lines = []
        g = self.options.gcs_port
        n = len(self.ports)
        lines.append(f"{n} vehicle{'s' if n > 1 else ''} up (logs in {self.log_dir}):")
        for p in self.ports:
            lines.append(f"  vehicle {p.vehicle}: MAVLink system id {p.sysid}, sends to udp {LOOPBACK}:{p.gcs_port}"
                         + (f" and {LOOPBACK}:{p.mavsdk_port}" if p.mavsdk_port else "")
                         + f", listens on udp {LOOPBACK}:{p.mavlink_port}")
        first = self.ports[0]
        lines += [
            "",
            "Connect a ground station:",
            f"  QGroundControl: nothing to set up, it listens on UDP {g} (Application Settings > Comm Links:"
            f" UDP, port {g})",
            f"  MAVProxy:       mavproxy.py --master=udpin:{LOOPBACK}:{g}"
            + (f"    (or --master=udpout:{LOOPBACK}:{first.mavlink_port} while QGroundControl holds {g})"),
        ]
        if first.mavsdk_port is not None:
            lines.append(f"  MAVSDK:         System().connect(system_address=\"udpin://0.0.0.0:{first.mavsdk_port}\")"
                         f"   (C++: \"udpin://0.0.0.0:{first.mavsdk_port}\")")
        lines.append(f"  pymavlink:      mavutil.mavlink_connection(\"udpout:{LOOPBACK}:{first.mavlink_port}\")"
                     "  then send a HEARTBEAT")
        if n > 1:
            lines.append(f"  vehicle i listens on udp {LOOPBACK}:{VEHICLE_PORT_BASE}+i-1"
                         + (f", MAVSDK port {MAVSDK_PORT}+i-1" if first.mavsdk_port else "")
                         + " (see the table above)")
        lines += ["", "Processes: " + ", ".join(f"{mp.name} (pid {mp.pid})" for mp in self.processes),
                  "Ctrl-C stops all processes."]
        return "\n".join(lines)


# --------------------------------------------------------------------------
# vtol-sitl up
# --------------------------------------------------------------------------
def build_parser(prog: str = "vtol-sitl up") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=prog,
        description="Start simulator, controller and MAVLink adapter in real time, for ground stations "
                    "(QGroundControl, MAVProxy, MAVSDK). Ctrl-C stops them.",
    )
    p.add_argument("--vehicles", type=int, default=1, metavar="N",
                   help="vehicles, each with its own system id (1..N) and ports (default 1)")
    p.add_argument("--speed", type=float, default=1.0,
                   help="1 = real time (default), s = s x real time, 0 = as fast as lockstep allows")
    p.add_argument("--home", default=None, metavar="LAT,LON,ALT",
                   help="home position (deg, deg, m AMSL; default the adapter's, 47.397742,8.545594,488)")
    p.add_argument("--gcs-port", type=int, default=GCS_PORT,
                   help=f"UDP port the adapters send to, where a ground station listens (default {GCS_PORT})")
    p.add_argument("--no-mavsdk", action="store_true", help=f"do not also send to {MAVSDK_PORT}+i for MAVSDK")
    p.add_argument("--disturbance", choices=("none", "paper"), default=None,
                   help="external disturbance in the simulator (default: the simulator's, none)")
    p.add_argument("--logs", default=None, metavar="DIR", help="folder for the processes' logs (default: temporary)")
    p.add_argument("--tlog", default=None, metavar="PATH", help="adapter tlog (vehicle n>1 gets -n before .tlog)")
    p.add_argument("--state-dir", default=None, metavar="DIR",
                   help="folder kept across runs (0700): the zenoh credential and the adapters' signing clocks "
                        "(default: a new credential in the run's folder every run)")
    p.add_argument("--signing-key", default=None, metavar="FILE",
                   help="MAVLink 2 signing for every adapter (see python -m link --help): unsigned input refused")
    add_flight_environment_arguments(p)
    return p


def add_flight_environment_arguments(p: argparse.ArgumentParser) -> None:
    """``--estimator``, ``--no-sensors``, ``--wind``, ``--seed`` of ``vtol-sitl up`` and ``vtol-sitl fly``."""
    p.add_argument("--estimator", choices=("ekf", "truth"), default="ekf",
                   help="what the controller flies on: the EKF on the simulated sensors (default) or the "
                        "simulator's true state")
    p.add_argument("--no-sensors", action="store_true",
                   help="simulate no sensors (with --estimator truth: the controller flies on the state alone)")
    p.add_argument("--wind", choices=("none", "light", "moderate", "severe"), default="none",
                   help="Dryden turbulence in the simulator (default none)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise and the turbulence (default 0)")


def flight_environment_args(estimator: str = "ekf", sensors: bool = True, wind: str = "none",
                            seed: int = 0) -> tuple[list[str], list[str]]:
    """``(simulator arguments, controller arguments)`` for an estimator, sensors, wind and seed."""
    if estimator == "ekf" and not sensors:
        raise LaunchError("--estimator ekf flies on the sensors: drop --no-sensors or use --estimator truth")
    if seed < 0:
        raise LaunchError(f"--seed {seed}: must not be negative")
    sim = (["--sensors"] if sensors else []) + (["--wind", wind] if wind != "none" else [])
    sim += ["--seed", str(seed)] if sensors or wind != "none" else []
    return sim, ["--estimator", estimator]


def main(argv: list[str] | None = None, prog: str = "vtol-sitl up") -> int:
    args = build_parser(prog).parse_args(argv)
    if args.home is not None:
        from link.mission.files import Home

        Home.parse(args.home)  # one clear line if malformed
    if not 1 <= args.gcs_port <= 65535:
        raise LaunchError(f"--gcs-port {args.gcs_port}: not a port")
    if args.signing_key:
        from link.signing import load_signing_key

        load_signing_key(args.signing_key)  # one clear line if missing or empty
    sim_env, ctl_env = flight_environment_args(args.estimator, not args.no_sensors, args.wind, args.seed)
    opts = StackOptions(
        vehicles=args.vehicles, speed=args.speed, home=args.home, gcs_port=args.gcs_port,
        mavsdk=not args.no_mavsdk, log_dir=Path(args.logs) if args.logs else None,
        tlog=Path(args.tlog) if args.tlog else None,
        sim_args=(["--disturbance", args.disturbance] if args.disturbance else []) + sim_env,
        controller_args=ctl_env,
        state_dir=Path(args.state_dir) if args.state_dir else None,
        signing_key=Path(args.signing_key) if args.signing_key else None,
    )
    stack = Stack(opts)

    def terminate(signum, frame):  # SIGTERM: stop like Ctrl-C
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, terminate)
    signal.signal(signal.SIGINT, signal.default_int_handler)  # even if started with SIGINT ignored (`&`)
    print(f"{prog}: starting {args.vehicles * 3} processes (the first start compiles kernels; "
          "this can take a minute)...", flush=True)
    interrupted = False
    dead = None
    try:
        stack.start()
        print(stack.connection_text(), flush=True)
        dead = stack.watch()
    except KeyboardInterrupt:
        interrupted = True
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not cut the stop short
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        try:
            results = stack.stop()
        finally:
            signal.signal(signal.SIGINT, signal.default_int_handler)
            signal.signal(signal.SIGTERM, previous)
    if dead is not None:
        print(f"{prog}: {dead.why()}", file=sys.stderr)
        for line in dead.tail(8)[:-1]:
            print(f"  | {line}", file=sys.stderr)
        print(f"{prog}: stopped the others: " + ", ".join(f"{n} ({rc})" for n, rc in results if n != dead.name),
              file=sys.stderr)
        return 1
    if interrupted:
        print(f"{prog}: stopped " + ", ".join(f"{n} (exit {rc})" for n, rc in results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
