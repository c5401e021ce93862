"""Fuzzing the MAVLink adapter: >= 100,000 bad frames at a real adapter, and atheris.

The whole stack runs (simulator, controller, adapter: real processes over
real zenoh and UDP). From 16 UDP sockets (more than the adapter remembers as
peers) the test sends at least 100,000 datagrams of these kinds:

- ``garbage``: random bytes, 1..300 long;
- ``truncated``: a valid frame of a handled message cut short;
- ``bad_crc``: a valid frame with its checksum broken;
- ``absurd``: a valid frame (pymavlink-encoded) of a handled message with
  NaN, inf, huge or negative fields and random targets;
- ``any_id``: a valid frame of any message in the common dialect;
- ``unknown_id``: a MAVLink 2 frame whose message id is in no dialect;
- ``flood``: bursts of one well-formed request (PARAM_REQUEST_LIST,
  MISSION_REQUEST_LIST, REQUEST_MESSAGE, PING) that each ask for answers.

A separate ground station counts HEARTBEAT and ATTITUDE before, during and
after; the adapter must stay up, keep its telemetry rate and then answer a
well-formed client (parameter read; mission, fence and rally upload and
download). Counts are printed.

The coverage-guided target (atheris over the adapter's handlers,
tests/fuzz_link_handlers.py) runs as a bounded subprocess.
"""

from __future__ import annotations

import collections
import math
import os
import random
import re
import socket
import subprocess
import sys
import threading
import time

import pytest
from link_harness import (HOME, REPO, fields, ground_station, handled_message_ids, item, stack, valid_frame,
                          wait_ready)
from sitl.runtime.process import child_env  # noqa: E402
from pymavlink.dialects.v20 import common as M

pytestmark = pytest.mark.faults

N_FRAMES = 100_000
N_SOCKETS = 16
BURST = 200  # datagrams, then a pause: ~8k datagrams/s, about what the adapter reads on this machine
ATHERIS_RUNS = 50_000

HANDLED = list(handled_message_ids())  # every message the adapter has a handler for
KNOWN_IDS = set(M.mavlink_map)


def _unknown_id_frame(rng: random.Random) -> bytes:
    while True:
        mid = rng.randrange(0, 1 << 24)
        if mid not in KNOWN_IDS:
            break
    payload = rng.randbytes(rng.randrange(0, 40))
    hdr = bytes([0xFD, len(payload), 0, 0, rng.randrange(256), 255, 190,
                 mid & 0xFF, (mid >> 8) & 0xFF, mid >> 16])
    return hdr + payload + rng.randbytes(2)


def _flood_frames(mav: M.MAVLink) -> list[bytes]:
    return [
        mav.param_request_list_encode(1, 1).pack(mav),
        mav.mission_request_list_encode(1, 1, 0).pack(mav),
        mav.mission_request_list_encode(1, 1, M.MAV_MISSION_TYPE_FENCE).pack(mav),
        mav.mission_request_list_encode(1, 1, M.MAV_MISSION_TYPE_RALLY).pack(mav),
        mav.command_long_encode(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                                0, 0, 0, 0, 0, 0).pack(mav),
        mav.ping_encode(1, 2, 0, 0).pack(mav),
    ]


RATE_SETTERS = {M.MAVLINK_MSG_ID_REQUEST_DATA_STREAM}


def _sets_a_rate(frame: bytes) -> bool:
    """A stream-rate request (REQUEST_DATA_STREAM, or COMMAND_LONG/INT SET_MESSAGE_INTERVAL).

    Left out of the network flood so the telemetry rate measured is the
    adapter's own, not one a fuzzed request legitimately asked for (atheris
    and tests/test_link_adapter.py fuzz these in-process). The command id sits
    at payload offset 28 in both COMMAND_LONG and COMMAND_INT.
    """
    mid = frame[7] | frame[8] << 8 | frame[9] << 16
    if mid in RATE_SETTERS:
        return True
    if mid in (M.MAVLINK_MSG_ID_COMMAND_LONG, M.MAVLINK_MSG_ID_COMMAND_INT) and len(frame) >= 40:
        return (frame[38] | frame[39] << 8) == M.MAV_CMD_SET_MESSAGE_INTERVAL
    return False


def _valid(rng: random.Random, ids, **kw) -> bytes:
    while True:
        f = valid_frame(rng, rng.choice(ids), **kw)
        if not _sets_a_rate(f):
            return f


def fuzz_corpus(rng: random.Random, n: int):
    """(kind, datagram) pairs; the kinds are listed in the module docstring."""
    mav = M.MAVLink(None, 255, 190)
    flood = _flood_frames(mav)
    ids = sorted(KNOWN_IDS)
    out = 0
    while out < n:
        r = rng.random()
        if r < 0.15:
            yield "garbage", rng.randbytes(rng.randrange(1, 300))
            out += 1
        elif r < 0.25:
            f = _valid(rng, HANDLED)
            yield "truncated", f[: rng.randrange(1, len(f))]
            out += 1
        elif r < 0.35:
            f = bytearray(_valid(rng, HANDLED))
            f[-1 - rng.randrange(2)] ^= 1 << rng.randrange(8)
            yield "bad_crc", bytes(f)
            out += 1
        elif r < 0.70:
            yield "absurd", _valid(rng, HANDLED, target=(rng.choice([1, 1, 1, 0, 7]), 1))
            out += 1
        elif r < 0.80:
            yield "any_id", _valid(rng, ids)
            out += 1
        elif r < 0.99:
            yield "unknown_id", _unknown_id_frame(rng)
            out += 1
        else:
            f = rng.choice(flood)
            for _ in range(min(30, n - out)):
                yield "flood", f
                out += 1


class Tap:
    """Every datagram arriving at the ground-station port, timestamped, read by a thread.

    Raw (no parsing while the flood runs), with a large receive buffer, so what
    is counted is what the adapter sent, not what a busy test process managed
    to read. The adapter sends one frame per datagram; its message id is read
    from the MAVLink 2 header.
    """

    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for opt in (getattr(socket, "SO_RCVBUFFORCE", None), socket.SO_RCVBUF):
            if opt is None:
                continue
            try:
                self.sock.setsockopt(socket.SOL_SOCKET, opt, 16 << 20)
                break
            except OSError:
                continue
        self.sock.bind(("127.0.0.1", port))
        self.sock.settimeout(0.1)
        self.got: list[tuple[float, int]] = []
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.sock.recv(65535)
            except (socket.timeout, OSError):
                continue
            if len(data) >= 10 and data[0] == 0xFD and data[5] == 1:
                self.got.append((time.monotonic(), data[7] | data[8] << 8 | data[9] << 16))

    def rates(self, t0: float, t1: float) -> tuple[float, float]:
        """HEARTBEAT/s and ATTITUDE/s received in [t0, t1)."""
        ids = [mid for t, mid in list(self.got) if t0 <= t < t1]
        return (ids.count(M.MAVLINK_MSG_ID_HEARTBEAT) / (t1 - t0), ids.count(M.MAVLINK_MSG_ID_ATTITUDE) / (t1 - t0))

    def close(self) -> None:
        self._stop.set()
        self._t.join(2)
        self.sock.close()


def tlog_inbound(path) -> collections.Counter:
    """Messages the adapter decoded and recorded from others (source system not 1), by name."""
    data = path.read_bytes()
    out = collections.Counter()
    i, n = 0, len(data)
    while i + 8 < n:
        j = i + 8
        magic = data[j]
        if magic == 0xFD:
            size = 12 + data[j + 1] + (13 if data[j + 2] & 1 else 0)
            src, mid = data[j + 5], data[j + 7] | data[j + 8] << 8 | data[j + 9] << 16
        elif magic == 0xFE:
            size = 8 + data[j + 1]
            src, mid = data[j + 3], data[j + 5]
        else:
            break  # not a frame start: the writer records whole frames only
        if src != 1:
            out[M.mavlink_map[mid].msgname if mid in M.mavlink_map else "unknown"] += 1
        i = j + size
    return out


@pytest.fixture(scope="module")
def fuzz_stack(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fuzz")
    with stack(tmp, speed=1.0) as s:
        gcs = ground_station(s.gcs_port)
        try:
            wait_ready(gcs, s.procs["link"])
            s.gcs = gcs
            s.link_addr = s.link_address()
            yield s
        finally:
            gcs.close()


def test_100k_fuzzed_frames_at_the_adapter_port(fuzz_stack):
    s, gcs = fuzz_stack, fuzz_stack.gcs
    rng = random.Random(20261213)
    tc = time.monotonic()
    corpus = list(fuzz_corpus(rng, N_FRAMES))
    print(f"\nfuzz: corpus of {len(corpus)} built in {time.monotonic() - tc:.1f} s")
    socks = []
    for _ in range(N_SOCKETS):
        k = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        k.bind(("127.0.0.1", 0))
        k.setblocking(False)
        socks.append(k)
    sent = collections.Counter()
    send_errors = 0
    replies = collections.Counter()
    gcs.close()  # the tap takes the ground-station port while the flood runs
    tap = Tap(s.gcs_port)
    try:
        time.sleep(3.0)
        t0 = time.monotonic()
        hb0, att0 = tap.rates(t0 - 3.0, t0)
        for i in range(0, len(corpus), BURST):
            for j, (kind, data) in enumerate(corpus[i:i + BURST]):
                try:
                    socks[(i + j) % N_SOCKETS].sendto(data, s.link_addr)
                    sent[kind] += 1
                except OSError:
                    send_errors += 1
            time.sleep(0.02)
            for k in socks:  # the adapter answers its peers: read what the fuzzers got
                while True:
                    try:
                        data = k.recv(65535)
                    except (BlockingIOError, OSError):
                        break
                    if len(data) >= 10 and data[0] == 0xFD:  # one frame per datagram: read its id
                        mid = data[7] | data[8] << 8 | data[9] << 16
                        replies[M.mavlink_map[mid].msgname if mid in M.mavlink_map else mid] += 1
        t1 = time.monotonic()
        t_flood = t1 - t0
        assert s.procs["link"].alive, "adapter died:\n" + s.log("link")[-3000:]
        time.sleep(3.0)
        t2 = time.monotonic()
        hb1, att1 = tap.rates(t0, max(t1, t0 + 3.0))
        hb2, att2 = tap.rates(t2 - 3.0, t2)
    finally:
        tap.close()
        for k in socks:
            k.close()
        s.gcs = gcs = ground_station(s.gcs_port)
    if True:
        # A well-formed client is still answered: parameter read, mission, fence and rally points.
        assert gcs.wait("HEARTBEAT", 5.0) is not None
        pv = gcs.param_get("MIS_TAKEOFF_ALT")
        # (the fuzz may well have cleared or replaced the mission, the fence or the rally points (mission types
        # and commands of every kind are in the corpus): clear all three, upload each, then download it)
        cleared = gcs.clear(mission_type=M.MAV_MISSION_TYPE_ALL)
        sent_items = [item(0, M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL_INT, lat=HOME[0], lon=HOME[1], z=HOME[2]),
                      item(1, M.MAV_CMD_NAV_TAKEOFF, lat=0, lon=0, z=5.0),
                      item(2, lat=HOME[0] + 0.0001, lon=HOME[1], z=5.0),
                      item(3, M.MAV_CMD_NAV_LAND, lat=0, lon=0, z=0.0)]
        up = gcs.upload(sent_items)
        got_items = gcs.download()
        cnt = len(got_items)
        fence = [item(k, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, M.MAV_FRAME_GLOBAL_INT, p1=4, lat=a, lon=b, z=0,
                      mission_type=M.MAV_MISSION_TYPE_FENCE)
                 for k, (a, b) in enumerate(((HOME[0] - 0.001, HOME[1] - 0.001), (HOME[0] + 0.001, HOME[1] - 0.001),
                                             (HOME[0] + 0.001, HOME[1] + 0.001), (HOME[0] - 0.001, HOME[1] + 0.001)))]
        rally = [item(0, M.MAV_CMD_NAV_RALLY_POINT, lat=HOME[0] + 0.0002, lon=HOME[1], z=10.0,
                      mission_type=M.MAV_MISSION_TYPE_RALLY)]
        up_fence = gcs.upload(fence, mission_type=M.MAV_MISSION_TYPE_FENCE)
        up_rally = gcs.upload(rally, mission_type=M.MAV_MISSION_TYPE_RALLY)
        got_fence = gcs.download(mission_type=M.MAV_MISSION_TYPE_FENCE)
        got_rally = gcs.download(mission_type=M.MAV_MISSION_TYPE_RALLY)

        decoded = tlog_inbound(s.tlog)
        total = sum(sent.values())
        print(f"\nfuzz: {total} datagrams sent in {t_flood:.1f} s by kind {dict(sorted(sent.items()))}; "
              f"{send_errors} send errors")
        print(f"fuzz: decoded and recorded by the adapter: {sum(decoded.values())} messages, "
              f"{dict(decoded.most_common(8))}")
        print(f"fuzz: replies to the fuzzers by type {dict(replies.most_common(12))}")
        print(f"fuzz: HEARTBEAT/s before {hb0:.2f} during {hb1:.2f} after {hb2:.2f}; "
              f"ATTITUDE/s before {att0:.1f} during {att1:.1f} after {att2:.1f}")
        print(f"fuzz: after: PARAM_VALUE {pv is not None}, mission upload "
              f"{None if up is None else M.enums['MAV_MISSION_RESULT'][up.type].name}, download of {cnt} items")

        assert total >= N_FRAMES
        assert s.procs["link"].alive
        assert hb1 >= 0.7 and hb2 >= 0.6  # 1 Hz heartbeat held through the flood and after it
        assert att1 >= 0.5 * att0 and att2 >= 0.7 * att0  # the attitude stream held too
        assert pv is not None and math.isfinite(pv.param_value)
        assert cleared is not None and cleared.type == M.MAV_MISSION_ACCEPTED
        assert up is not None and up.type == M.MAV_MISSION_ACCEPTED
        assert [fields(m) for m in got_items] == [fields(m) for m in sent_items]
        assert up_fence.type == up_rally.type == M.MAV_MISSION_ACCEPTED
        assert [fields(m) for m in got_fence] == [fields(m) for m in fence]
        assert [fields(m) for m in got_rally] == [fields(m) for m in rally]
        assert replies["PARAM_VALUE"] + replies["MISSION_COUNT"] + replies["COMMAND_ACK"] > 0  # it did listen
        log = s.log("link")
        assert "Traceback" not in log and "handler for" not in log, log[-3000:]
        for role in ("sim", "controller"):
            assert s.procs[role].alive, s.log(role)[-2000:]


def test_atheris_over_the_handlers_bounded(tmp_path):
    pytest.importorskip("atheris")
    target = REPO / "tests" / "fuzz_link_handlers.py"
    t0 = time.monotonic()
    out = subprocess.run([sys.executable, str(target), f"-runs={ATHERIS_RUNS}", "-seed=6",
                          f"-artifact_prefix={tmp_path}{os.sep}", "-max_len=512"],
                         capture_output=True, text=True, env=child_env(), cwd=REPO, timeout=300)
    dt = time.monotonic() - t0
    text = out.stdout + out.stderr
    done = re.search(r"#(\d+)\s+DONE\s+cov: (\d+) ft: (\d+) corp: (\d+)", text)
    print(f"\natheris: exit {out.returncode} in {dt:.1f} s: "
          + (f"{done.group(1)} runs, cov {done.group(2)}, features {done.group(3)}, corpus {done.group(4)}"
             if done else "no summary"))
    assert out.returncode == 0, text[-4000:]
    assert done is not None and int(done.group(1)) >= ATHERIS_RUNS
    assert not list(tmp_path.glob("crash-*")), text[-4000:]
