"""controller.transport.bus: the embedded default topology, over real zenoh sessions on loopback."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from controller.transport.bus import (
    DEFAULT_LEASE_MS,
    BusConfig,
    LivelinessWatch,
    Topology,
    add_bus_arguments,
    bus_config_from_args,
    open_session,
    socket_dir,
    wait_matching,
)
from procfs import socket_inodes

ROOT = Path(__file__).resolve().parents[1]


def test_default_config_is_loopback_peer_without_discovery():
    d = Topology(7000, 7001).controller().to_dict()
    assert d["mode"] == "peer"
    assert d["scouting"]["multicast"]["enabled"] is False
    assert d["scouting"]["gossip"]["enabled"] is False
    assert d["listen"]["endpoints"] == ["tcp/127.0.0.1:7001"]
    assert d["connect"]["endpoints"] == [f"unixsock-stream/{socket_dir()}/vtol-sitl-{os.getuid()}-sim-7000.sock"]
    assert Topology(7000, 7001, local_socket=False).controller().connect == ("tcp/127.0.0.1:7000",)
    assert d["transport"]["link"]["tx"]["lease"] == DEFAULT_LEASE_MS
    # zenoh's own peer default would listen on every interface: never left empty-handed
    assert BusConfig().to_dict()["listen"]["endpoints"] == []


def test_topology_roles_and_args():
    t = Topology(7100, 7101)
    sock = f"unixsock-stream/{socket_dir()}/vtol-sitl-{os.getuid()}-sim-7100.sock"
    assert t.sim().listen == ("tcp/127.0.0.1:7100", sock) and t.sim().connect == ()
    assert t.link().connect == ("tcp/127.0.0.1:7100", "tcp/127.0.0.1:7101") and t.link().listen == ()
    assert t.args("controller") == ["--listen", "tcp/127.0.0.1:7101", "--connect", sock]
    with pytest.raises(ValueError):
        t.for_role("router")
    f = Topology.free()
    assert f.sim_port != f.controller_port


def test_arguments_and_role_defaults():
    p = argparse.ArgumentParser()
    add_bus_arguments(p)
    assert bus_config_from_args(p.parse_args(["--zenoh-credential", "none"]), "link") == Topology().link()
    authed = bus_config_from_args(p.parse_args([]), "link")  # the state folder's credential, as the link
    assert authed.auth is not None and authed.auth.role == "link" and authed.connect == Topology().link().connect
    assert bus_config_from_args(p.parse_args(["--zenoh-config", "x.json5"]), "link").auth is None  # it overrides
    cfg = bus_config_from_args(p.parse_args(["--connect", "tcp/10.0.0.2:9000", "--zenoh-lease-ms", "500"]), "link")
    assert cfg.connect == ("tcp/10.0.0.2:9000",) and cfg.lease_ms == 500
    with pytest.raises(FileNotFoundError):
        bus_config_from_args(p.parse_args(["--zenoh-config", "/nonexistent.json5"])).to_zenoh()


@pytest.mark.parametrize("local_socket", [True, False], ids=["unix socket", "tcp"])
def test_direct_connection_liveliness_and_data(local_socket):
    topo = Topology.free(local_socket=local_socket)
    sim = open_session(topo.sim())
    seen = []
    try:
        watch = LivelinessWatch(sim, "vtol/t/alive/controller", seen.append)
        assert not watch.present
        ctl = open_session(topo.controller())
        try:
            token = ctl.liveliness().declare_token("vtol/t/alive/controller")
            assert watch.wait(10.0)
            got = []
            sim.declare_subscriber("vtol/t/x", lambda s: got.append(s.payload.to_bytes()))
            pub = ctl.declare_publisher("vtol/t/x")
            assert wait_matching(pub, 10.0)
            deadline = time.monotonic() + 5
            while not got and time.monotonic() < deadline:
                pub.put(b"hello")  # matched does not mean the first put arrives: repeat
                time.sleep(0.01)
            assert got and set(got) == {b"hello"}
            token.undeclare()
            deadline = time.monotonic() + 5
            while watch.present and time.monotonic() < deadline:
                time.sleep(0.01)
            assert not watch.present
            assert seen == [True, False]
        finally:
            ctl.close()
    finally:
        sim.close()


def test_a_killed_simulators_socket_file_is_listened_on_again(tmp_path):
    topo = Topology.free()
    path = Path(topo.sim_socket_endpoint.split("/", 1)[1])
    code = ("import sys, time; sys.path.insert(0, sys.argv[1]); from controller.transport.bus import Topology, open_session; "
            "s = open_session(Topology(int(sys.argv[2]), int(sys.argv[3])).sim()); print('up', flush=True); "
            "time.sleep(60)")
    child = subprocess.Popen([sys.executable, "-c", code, str(ROOT), str(topo.sim_port), str(topo.controller_port)],
                             stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "up"
        assert path.exists()
    finally:
        child.kill()  # SIGKILL: zenoh cannot remove its socket file
        child.wait()
    assert path.exists()  # left behind
    sim = open_session(topo.sim())  # the restarted simulator
    try:
        ctl = open_session(topo.controller())
        try:
            got = []
            sim.declare_subscriber("vtol/t/y", lambda s: got.append(s.payload.to_bytes()))
            pub = ctl.declare_publisher("vtol/t/y")
            deadline = time.monotonic() + 10
            while not got and time.monotonic() < deadline:
                pub.put(b"again")
                time.sleep(0.01)
            assert got and set(got) == {b"again"}
        finally:
            ctl.close()
    finally:
        sim.close()
    assert not path.exists()  # a clean close removes it


def _links_to(port: int) -> tuple[int, int]:
    """(unix sockets, TCP sockets connected to ``port``) this process holds."""
    inodes = socket_inodes()
    unix = sum(1 for ln in Path("/proc/net/unix").read_text().splitlines()[1:] if ln.split()[6] in inodes)
    tcp = sum(1 for ln in Path("/proc/net/tcp").read_text().splitlines()[1:]
              if ln.split()[9] in inodes and int(ln.split()[2].split(":")[1], 16) == port)
    return unix, tcp


@pytest.mark.parametrize("how", ["default", "sim --listen tcp", "local_socket=False"])
def test_which_link_the_controller_takes(how):
    topo = Topology.free(local_socket=how != "local_socket=False")
    p = argparse.ArgumentParser()
    add_bus_arguments(p)
    if how == "sim --listen tcp":  # e.g. a simulator opened up to the network, a default controller here
        listen = bus_config_from_args(p.parse_args(["--listen", topo.sim_endpoint]), "sim").listen
        assert listen == (topo.sim_endpoint, topo.sim_socket_endpoint)
    else:
        listen = topo.sim().listen
    code = ("import sys, time; sys.path.insert(0, sys.argv[1]); from controller.transport.bus import BusConfig, open_session; "
            "s = open_session(BusConfig(listen=tuple(sys.argv[2:]))); "
            "s.declare_subscriber('vtol/t/z', lambda x: None); print('up', flush=True); time.sleep(60)")
    sim = subprocess.Popen([sys.executable, "-c", code, str(ROOT), *listen], stdout=subprocess.PIPE, text=True)
    try:
        assert sim.stdout.readline().strip() == "up"
        ctl = open_session(topo.controller())
        try:
            pub = ctl.declare_publisher("vtol/t/z")
            assert wait_matching(pub, 10.0)
            unix, tcp = _links_to(topo.sim_port)
            assert (unix, tcp) == ((0, 1) if how == "local_socket=False" else (1, 0))
        finally:
            ctl.close()
    finally:
        sim.kill()
        sim.wait()
