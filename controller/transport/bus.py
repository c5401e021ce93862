"""Zenoh sessions for every process: the embedded default and the endpoints of a run across hosts.

The embedded default topology
-----------------------------
Every process is a zenoh *peer* with multicast scouting and gossip off and no
router. In that mode a peer does not forward between two other peers
(measured), so each process connects directly to every process it exchanges
data with. Everything binds to loopback (127.0.0.1) only; the launcher picks
two free TCP ports ``S`` and ``C``, and the lockstep pair talks over a unix
socket named after ``S`` (``U`` = ``unixsock-stream/<dir>/vtol-sitl-<uid>-sim-S.sock``,
``<dir>`` = ``$XDG_RUNTIME_DIR`` or the temp dir: one round trip ~15 us
shorter than over tcp loopback, measured in ``benchmarks/README.md``)::

    sim        (python -m sitl)        listen  tcp/127.0.0.1:S, U
    controller (python -m controller)  listen  tcp/127.0.0.1:C   connect U
    link       (python -m link)                                  connect tcp/127.0.0.1:S, tcp/127.0.0.1:C

``Topology(local_socket=False)`` connects the controller to ``tcp/127.0.0.1:S``
instead, as a controller on another host would. A simulator given ``--listen``
endpoints also offers the unix socket of each TCP port it listens on, so a
default controller on the same host still finds it.

    sim <-> controller : state (sim -> ctl), command (ctl -> sim), liveliness both ways
    sim  -> link       : state, sim status, events; liveliness
    controller <-> link: status, events (ctl -> link), requests (link -> ctl, queries); liveliness

The side that is restarted most (controller, link) is the one that connects,
so a restart reconnects at once; a configured ``connect`` endpoint is retried
every 100-250 ms after its peer dies, so the other direction comes back within
about a quarter of a second of the peer listening again. Without flags the
processes use ``S = 7447`` and ``C = 7448`` (:data:`DEFAULT_SIM_PORT`,
:data:`DEFAULT_CONTROLLER_PORT`; ``bus_config_from_args(args, role)``).

Several simulations on one machine: give each a distinct vehicle id (the
``vtol/<id>/`` key prefix of :class:`controller.transport.keys.Keys`) *and* its own pair
of ports; processes of different pairs never connect, so there is no
crosstalk even with equal ids.

Transport settings of the default (measured on this machine, see
``benchmarks/README.md``): ``transport.unicast.lowlatency`` (which needs
``qos`` off) and express publishers on the lockstep keys; a link lease of
1000 ms (:data:`DEFAULT_LEASE_MS`) so a hung peer (SIGSTOP) is dropped after
about a second instead of zenoh's 10 s; a killed peer is seen through its
liveliness token within milliseconds. Peers that disagree on ``lowlatency``
still connect.

Runs across hosts: ``--listen tcp/<ip>:<port>`` on one side and
``--connect tcp/<ip>:<port>`` on the other, or ``--zenoh-config FILE`` in
zenoh's own JSON5 format (used as it is; ``--listen``/``--connect`` are added
to it). Listening on anything but loopback exposes the vehicle's command keys
to that network: zenoh here has no authentication.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import threading
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import zenoh

from controller.transport.ports import free_tcp_port

__all__ = [
    "BusConfig",
    "Topology",
    "LivelinessWatch",
    "open_session",
    "add_bus_arguments",
    "bus_config_from_args",
    "tcp_endpoint",
    "unix_endpoint",
    "sim_socket_endpoint",
    "wait_matching",
    "DEFAULT_SIM_PORT",
    "DEFAULT_CONTROLLER_PORT",
    "DEFAULT_LEASE_MS",
]

DEFAULT_SIM_PORT = 7447
DEFAULT_CONTROLLER_PORT = 7448
DEFAULT_LEASE_MS = 1000  # ms, transport.link.tx.lease: a hung peer is dropped after about this
LOOPBACK = "127.0.0.1"
ROLES = ("sim", "controller", "link")


def tcp_endpoint(port: int, host: str = LOOPBACK) -> str:
    """``tcp/<host>:<port>``."""
    return f"tcp/{host}:{int(port)}"


def unix_endpoint(path: str | Path) -> str:
    """``unixsock-stream/<path>`` (zenoh's local stream socket)."""
    return f"unixsock-stream/{Path(path)}"


def socket_dir() -> Path:
    """Where the topology's unix sockets live: ``$XDG_RUNTIME_DIR``, else the temp dir."""
    d = os.environ.get("XDG_RUNTIME_DIR")
    return Path(d) if d and Path(d).is_dir() else Path(tempfile.gettempdir())


def sim_socket_endpoint(port: int) -> str:
    """The unix socket a simulator listening on TCP ``port`` offers to controllers on this host."""
    # the user id in the name: in a shared temp dir another user's file (0600) must not be in the way
    return unix_endpoint(socket_dir() / f"vtol-sitl-{os.getuid()}-sim-{int(port)}.sock")


@dataclass(frozen=True)
class BusConfig:
    """Where a process listens, what it connects to, and the transport settings."""

    listen: tuple[str, ...] = ()  # zenoh endpoints, e.g. "tcp/127.0.0.1:7447"
    connect: tuple[str, ...] = ()
    config_file: str | None = None  # zenoh JSON5 config; listen/connect are added to it
    lowlatency: bool = True  # transport.unicast.lowlatency (qos off); ignored with config_file
    lease_ms: int = DEFAULT_LEASE_MS  # transport.link.tx.lease, ms; ignored with config_file

    def to_dict(self) -> dict:
        """The zenoh configuration of the embedded default (without ``config_file``)."""
        transport: dict = {"link": {"tx": {"lease": int(self.lease_ms)}}}
        if self.lowlatency:
            transport["unicast"] = {"lowlatency": True, "qos": {"enabled": False}}
        return {
            "mode": "peer",
            "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
            # zenoh's peer default listens on tcp/[::]:0 (every interface): never that.
            "listen": {"endpoints": list(self.listen)},
            "connect": {
                "endpoints": list(self.connect),
                "retry": {"period_init_ms": 100, "period_max_ms": 250, "period_increase_factor": 1.5},
            },
            "transport": transport,
        }

    def to_zenoh(self) -> "zenoh.Config":
        if self.config_file:
            path = Path(self.config_file)
            if not path.is_file():
                raise FileNotFoundError(f"zenoh config file not found: {path}")
            conf = zenoh.Config.from_file(str(path))
            if self.listen:
                conf.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
            if self.connect:
                conf.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
            return conf
        return zenoh.Config.from_json5(json.dumps(self.to_dict()))


@dataclass(frozen=True)
class Topology:
    """The embedded default topology of one simulation: two ports, three processes.

    ``Topology.free()`` picks two free ports for a launcher or a test; the
    members give each process its :class:`BusConfig` (module docstring).
    """

    sim_port: int = DEFAULT_SIM_PORT
    controller_port: int = DEFAULT_CONTROLLER_PORT
    host: str = LOOPBACK
    local_socket: bool = True  # the controller reaches the simulator over a unix socket

    @classmethod
    def free(cls, host: str = LOOPBACK, local_socket: bool = True) -> "Topology":
        a = free_tcp_port(host)
        b = free_tcp_port(host)
        while b == a:
            b = free_tcp_port(host)
        return cls(a, b, host, local_socket)

    @property
    def sim_endpoint(self) -> str:
        return tcp_endpoint(self.sim_port, self.host)

    @property
    def sim_socket_endpoint(self) -> str:
        """The simulator's unix socket: unique per TCP port, so per simulation on this host."""
        return sim_socket_endpoint(self.sim_port)

    @property
    def controller_endpoint(self) -> str:
        return tcp_endpoint(self.controller_port, self.host)

    def sim(self) -> BusConfig:
        local = (self.sim_socket_endpoint,) if self.local_socket else ()
        return BusConfig(listen=(self.sim_endpoint, *local))

    def controller(self) -> BusConfig:
        # one endpoint, not both: given the unix socket and TCP, zenoh links over whichever connects first
        to_sim = self.sim_socket_endpoint if self.local_socket else self.sim_endpoint
        return BusConfig(listen=(self.controller_endpoint,), connect=(to_sim,))

    def link(self) -> BusConfig:
        return BusConfig(connect=(self.sim_endpoint, self.controller_endpoint))

    def for_role(self, role: str) -> BusConfig:
        if role not in ROLES:
            raise ValueError(f"role must be one of {ROLES}, not {role!r}")
        return getattr(self, role)()

    def args(self, role: str) -> list[str]:
        """Command-line arguments giving ``role`` its endpoints (for launchers and tests)."""
        cfg = self.for_role(role)
        out: list[str] = []
        for e in cfg.listen:
            out += ["--listen", e]
        for e in cfg.connect:
            out += ["--connect", e]
        return out


def open_session(cfg: BusConfig) -> "zenoh.Session":
    """Open a zenoh session for ``cfg``.

    Returns before any connection exists: wait for a peer with
    :func:`wait_matching` or a :class:`LivelinessWatch` before relying on it.
    A unix socket it listens on is made owner-only (0600) whatever the umask:
    only its user's processes can connect, as with a file.
    """
    session = zenoh.open(cfg.to_zenoh())
    for ep in cfg.listen:
        if ep.startswith("unixsock-stream/"):
            try:
                os.chmod(ep.split("/", 1)[1], 0o600)
            except OSError:  # zenoh failed to create it: its own error says why
                pass
    return session


def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    """``--listen``, ``--connect`` (repeatable), ``--zenoh-config``, ``--zenoh-lease-ms``, ``--zenoh-no-lowlatency``."""
    g = parser.add_argument_group("zenoh")
    g.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                   help="zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable)")
    g.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                   help="zenoh endpoint to connect to (repeatable)")
    g.add_argument("--zenoh-config", default=None, metavar="FILE",
                   help="zenoh JSON5 config file (zenoh's own format) for runs across hosts")
    g.add_argument("--zenoh-lease-ms", type=int, default=DEFAULT_LEASE_MS, metavar="MS",
                   help=f"link lease: a hung peer is dropped after about this (default {DEFAULT_LEASE_MS})")
    g.add_argument("--zenoh-no-lowlatency", action="store_true",
                   help="zenoh's default batching transport instead of transport.unicast.lowlatency")


def bus_config_from_args(args: argparse.Namespace, role: str | None = None) -> BusConfig:
    """The :class:`BusConfig` of parsed ``args``.

    With ``role`` ("sim", "controller", "link") and neither ``--listen``,
    ``--connect`` nor ``--zenoh-config`` given, the role's endpoints of the
    default :class:`Topology` (ports 7447/7448) are used.
    """
    lease = getattr(args, "zenoh_lease_ms", DEFAULT_LEASE_MS)
    lowlatency = not getattr(args, "zenoh_no_lowlatency", False)
    if role is not None and not (args.listen or args.connect or args.zenoh_config):
        return replace(Topology().for_role(role), lease_ms=lease, lowlatency=lowlatency)
    listen = tuple(args.listen)
    if role == "sim" and not args.zenoh_config and not any(e.startswith("unixsock") for e in listen):
        for e in args.listen:  # the local socket of each TCP port, for a default controller on this host
            if e.startswith("tcp/") and e.rsplit(":", 1)[-1].isdigit():
                sock = sim_socket_endpoint(int(e.rsplit(":", 1)[-1]))
                if sock not in listen:
                    listen += (sock,)
    return BusConfig(listen, tuple(args.connect), args.zenoh_config, lowlatency=lowlatency, lease_ms=lease)


def wait_matching(publisher, timeout: float) -> bool:
    """Wait up to ``timeout`` s (wall) until ``publisher`` has a matching subscriber."""
    deadline = time.monotonic() + timeout
    while not publisher.matching_status:
        if time.monotonic() > deadline:
            return False
        time.sleep(0.005)
    return True


class LivelinessWatch:
    """Follows the liveliness token of one peer (``Keys.alive(role)``).

    ``present`` is True while the token exists; ``on_change(present)`` is
    called from a zenoh thread on every change (keep it short: set a flag,
    wake a loop). A killed peer's token disappears within milliseconds; a
    hung one when the link lease runs out.
    """

    def __init__(self, session: "zenoh.Session", key: str,
                 on_change: Callable[[bool], None] | None = None) -> None:
        self.key = key
        self._on_change = on_change
        self._count = 0  # tokens present (a restarted peer may briefly overlap)
        self._lock = threading.Lock()
        self._event = threading.Event()
        self._sub = session.liveliness().declare_subscriber(key, self._sample, history=True)

    @property
    def present(self) -> bool:
        return self._count > 0

    def _sample(self, sample) -> None:
        with self._lock:
            was = self._count > 0
            if sample.kind == zenoh.SampleKind.PUT:
                self._count += 1
            else:
                self._count = max(0, self._count - 1)
            now = self._count > 0
        if now:
            self._event.set()
        else:
            self._event.clear()
        if now != was and self._on_change is not None:
            self._on_change(now)

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until the peer is present; True if it is."""
        return self._event.wait(timeout)

    def close(self) -> None:
        try:
            self._sub.undeclare()
        except Exception:  # session already closed
            pass
