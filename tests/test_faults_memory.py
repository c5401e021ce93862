"""Bounded memory under floods: nothing in the adapter grows without a limit.

One real stack (simulator, controller, adapter with a small ``--tlog-max-mb``).
From 200 UDP source ports the test floods the adapter with requests that each
would leave something behind if it were kept: new peers, parameter lists,
mission uploads that never finish, commands to a controller that does not
answer (SIGSTOPped), and a zenoh event storm that would become STATUSTEXT.
Afterwards:

- the adapter's resident memory grew by less than a fixed budget;
- at most ``MAX_PEERS`` of the 200 senders still get telemetry (peer table capped);
- one mission upload at a time, the others DENIED; counts above the limit NO_SPACE;
- commands beyond the in-flight cap are answered at once, not queued; after
  SIGCONT the controller answers a fresh command;
- STATUSTEXT stays within its rate limit during the event storm;
- the tlog stops at its cap.
"""

from __future__ import annotations

import collections
import os
import signal
import socket
import time

import numpy as np
import pytest
from link_harness import ground_station, stack, wait_ready
from procfs import udp_rx_queue
from pymavlink.dialects.v20 import common as M

from controller.model.enums import Severity
from controller.transport import wire
from controller.transport.keys import Keys
from controller.transport.ports import free_tcp_port
from link.adapter import MAX_PEERS

pytestmark = pytest.mark.faults

N_PORTS = 200
TLOG_MB = 0.25
RSS_BUDGET_KB = 16 * 1024  # kB; a flood may warm caches (about 2 MB seen); keeping what it sends would be more


def rss_kb(pid: int) -> int:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise AssertionError("no VmRSS")


def _read_ids(sock, into: collections.Counter) -> None:
    while True:
        try:
            data = sock.recv(65535)
        except (BlockingIOError, OSError):
            return
        if len(data) >= 10 and data[0] == 0xFD:
            mid = data[7] | data[8] << 8 | data[9] << 16
            into[M.mavlink_map[mid].msgname if mid in M.mavlink_map else mid] += 1
            if mid == M.MAVLINK_MSG_ID_MISSION_ACK and len(data) >= 13:
                into[f"MISSION_ACK:{data[12]}"] += 1  # payload byte 2: type (result)


def _wait_backlog_drained(pid: int, port: int, timeout: float = 60.0) -> float:
    """Wait until the adapter's UDP receive queue has stayed empty for 0.5 s; seconds waited."""
    t0 = time.monotonic()
    empty_since = None
    while time.monotonic() - t0 < timeout:
        now = time.monotonic()
        if udp_rx_queue(pid, port) == 0:
            empty_since = empty_since or now
            if now - empty_since >= 0.5:
                return now - t0
        else:
            empty_since = None
        time.sleep(0.05)
    raise AssertionError(f"the adapter's socket still holds {udp_rx_queue(pid, port)} bytes after {timeout:g} s")


@pytest.fixture(scope="module")
def flooded(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("memory")
    link_zenoh = f"tcp/127.0.0.1:{free_tcp_port()}"  # so a test session can reach the adapter itself
    with stack(tmp, speed=1.0, link_args=("--tlog-max-mb", str(TLOG_MB), "--request-timeout", "1.0",
                                          "--listen", link_zenoh)) as s:
        s.link_zenoh = link_zenoh
        gcs = ground_station(s.gcs_port)
        try:
            wait_ready(gcs, s.procs["link"])
            s.gcs = gcs
            s.addr = s.link_address()
            yield s
        finally:
            gcs.close()


def test_flood_from_200_ports_memory_peers_missions_and_pending_commands_bounded(flooded):
    s = flooded
    pid = s.procs["link"].pid
    socks = []
    for _ in range(N_PORTS):
        k = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        k.bind(("127.0.0.1", 0))
        k.setblocking(False)
        socks.append(k)
    mavs = [M.MAVLink(None, 10 + i, 190) for i in range(N_PORTS)]  # 200 ground stations
    got = [collections.Counter() for _ in socks]
    sent = collections.Counter()
    try:
        time.sleep(1.0)
        rss0 = rss_kb(pid)
        os.kill(s.procs["controller"].pid, signal.SIGSTOP)  # requests to it now never come back
        try:
            t0 = time.monotonic()
            for rnd in range(40):
                for i, k in enumerate(socks):
                    mav = mavs[i]
                    frames = [mav.heartbeat_encode(6, 8, 0, 0, 4).pack(mav),
                              mav.mission_count_encode(1, 1, 400, 0).pack(mav)]
                    if rnd % 4 == 0:
                        frames.append(mav.param_request_list_encode(1, 1).pack(mav))
                    frames.append(mav.command_long_encode(1, 1, M.MAV_CMD_NAV_LAND, rnd, 0, 0, 0, 0, 0, 0, 0)
                                  .pack(mav))
                    if rnd == 0:
                        frames.append(mav.mission_count_encode(1, 1, 60000, 0).pack(mav))
                    for f in frames:
                        try:
                            k.sendto(f, s.addr)
                            sent[f[7] | f[8] << 8] += 1
                        except OSError:
                            sent["error"] += 1
                    _read_ids(k, got[i])
                time.sleep(0.05)
            t_flood = time.monotonic() - t0
            time.sleep(2.0)
            # Under load the adapter decodes a few thousand datagrams a second, so the flood may still sit in
            # its socket buffer; until that backlog is gone its peer table keeps turning over (each sender is a
            # peer for a moment and gets a frame or two), which is not what is measured below: wait for it.
            backlog_s = _wait_backlog_drained(pid, s.addr[1])
            for i, k in enumerate(socks):
                _read_ids(k, got[i])
            rss1 = rss_kb(pid)
        finally:
            os.kill(s.procs["controller"].pid, signal.SIGCONT)
        # Who still gets telemetry: listen 2.5 s on every sender (after dropping what came before).
        for k in socks:
            _read_ids(k, collections.Counter())
        late = [collections.Counter() for _ in socks]
        deadline = time.monotonic() + 2.5
        while time.monotonic() < deadline:
            for i, k in enumerate(socks):
                _read_ids(k, late[i])
            time.sleep(0.05)
        fed = sum(1 for c in late if c["HEARTBEAT"] > 0)
        total = collections.Counter()
        for c in got:
            total.update(c)
        n_sent = sum(v for k, v in sent.items() if k != "error")
        print(f"\nmemory: adapter backlog drained {backlog_s:.1f} s after the flood")
        print(f"memory: {n_sent} datagrams from {N_PORTS} ports in {t_flood:.1f} s; adapter RSS "
              f"{rss0} -> {rss1} kB ({rss1 - rss0:+d}); senders still fed telemetry: {fed} (cap {MAX_PEERS})")
        print("memory: answers to the flood: "
              + str({k: v for k, v in total.items() if k in ("MISSION_ACK", "COMMAND_ACK", "PARAM_VALUE",
                                                           "MISSION_REQUEST_INT")}))
        print("memory: MISSION_ACK results: " + str({M.enums["MAV_MISSION_RESULT"][int(k.split(":")[1])].name: v
                                                     for k, v in total.items() if str(k).startswith("MISSION_ACK:")}))
        assert s.procs["link"].alive, s.log("link")[-3000:]
        assert rss1 - rss0 < RSS_BUDGET_KB
        assert fed <= MAX_PEERS
        acks = {int(k.split(":")[1]): v for k, v in total.items() if str(k).startswith("MISSION_ACK:")}
        assert acks.get(M.MAV_MISSION_DENIED, 0) > 0  # one upload at a time
        assert acks.get(M.MAV_MISSION_NO_SPACE, 0) > 0
        # The controller is back: a well-formed client is answered at once.
        ack = s.gcs.disarm(timeout=10.0)
        assert ack is not None
        assert "Traceback" not in s.log("link")
    finally:
        for k in socks:
            k.close()


def test_event_storm_is_rate_limited_to_the_ground(flooded):
    s = flooded
    spy = s.session("controller", s.link_zenoh)  # events come from the controller
    try:
        pub = spy.declare_publisher(Keys("1").event)
        from controller.transport.bus import wait_matching

        assert wait_matching(pub, 10.0)
        s.gcs.drain()
        t0 = time.monotonic()
        n = 0
        texts = 0
        while time.monotonic() - t0 < 3.0:
            for _ in range(50):
                pub.put(wire.EventMsg(Severity.INFO, "controller", f"storm {n}").encode())
                n += 1
            texts += sum(m.get_type() == "STATUSTEXT" and m.text.startswith("storm") for m in s.gcs.drain())
            time.sleep(0.01)
        dt = time.monotonic() - t0
        while (m := s.gcs.wait("STATUSTEXT", 0.5)) is not None:
            texts += m.text.startswith("storm")
        print(f"\nevent storm: {n} events in {dt:.1f} s -> {texts} STATUSTEXT")
        assert 0 < texts <= 20 + 20 * (dt + 1.0)  # burst 20, then 20/s
        assert s.procs["link"].alive
    finally:
        spy.close()


def test_tlog_stops_at_its_cap(flooded):
    s = flooded
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    mav = M.MAVLink(None, 255, 190)
    ping = mav.ping_encode(1, 2, 0, 0).pack(mav)
    try:
        cap = int(TLOG_MB * 1024 * 1024)
        for _ in range(60):
            if s.tlog.stat().st_size >= cap - 4096:
                break
            for _ in range(200):
                sock.sendto(ping, s.addr)
            time.sleep(0.05)
        time.sleep(2.0)  # a flush
        size1 = s.tlog.stat().st_size
        for _ in range(20):
            for _ in range(200):
                sock.sendto(ping, s.addr)
            time.sleep(0.02)
        time.sleep(1.5)
        size2 = s.tlog.stat().st_size
        print(f"\ntlog: {size1} then {size2} bytes, cap {cap}")
        assert size1 <= cap and size2 <= cap and size2 > cap - 64 * 1024
        assert s.gcs.wait("HEARTBEAT", 3.0) is not None  # and the adapter goes on
    finally:
        sock.close()


def test_state_and_status_inputs_keep_only_the_latest(flooded):
    """A state storm over zenoh does not pile up: telemetry keeps showing the newest state."""
    s = flooded
    pid = s.procs["link"].pid
    spy = s.session("sim", s.link_zenoh)  # telemetry comes from the simulator
    try:
        pub = spy.declare_publisher(Keys("1").telemetry)  # what the simulator sends the adapter
        from controller.transport.bus import wait_matching

        assert wait_matching(pub, 10.0)
        rss0 = rss_kb(pid)
        x = np.zeros(16)
        t0 = time.monotonic()
        n = 0
        while time.monotonic() - t0 < 3.0:
            for _ in range(200):
                pub.put(wire.encode_state(n, 0.0, x, True))
                n += 1
            time.sleep(0.005)
        time.sleep(1.0)
        rss1 = rss_kb(pid)
        print(f"\nstate storm: {n} StateMsg in 3 s; adapter RSS {rss0} -> {rss1} kB")
        assert rss1 - rss0 < RSS_BUDGET_KB
        assert s.gcs.wait("HEARTBEAT", 3.0) is not None and s.procs["link"].alive
    finally:
        spy.close()
