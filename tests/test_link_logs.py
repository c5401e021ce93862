"""link.handlers.logs over real UDP: PX4's log protocol, served from the (stub) controller's logs."""

from __future__ import annotations

import random
import socket
import time

import pytest
from link_harness import LinkRig


@pytest.fixture
def rig(tmp_path):
    r = LinkRig(tmp_path, stub=True)
    r.gcs.conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)  # a log streams at 256 KB/s
    rng = random.Random(7)
    r.stub.logs = [("2025-01-01/12_00_00.ulg", 1735732800, bytes(rng.randrange(256) for _ in range(1000))),
                   ("2025-01-01/12_05_00.ulg", 1735733100, bytes(rng.randrange(256) for _ in range(5000)))]
    yield r
    r.close()


def _list(gcs, start=0, end=0xFFFF, n=None, timeout=3.0):
    gcs.mav.log_request_list_send(1, 1, start, end)
    entries = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = gcs.wait("LOG_ENTRY", max(deadline - time.monotonic(), 0.01))
        if m is None:
            break
        entries.append(m)
        if n is not None and len(entries) >= n or m.num_logs == 0 or m.id == m.last_log_num:
            break
    return entries


def _data(gcs, log_id, ofs, count, timeout=5.0):
    """The LOG_DATA answering one request, until the bytes asked for came (or a short or empty one)."""
    gcs.mav.log_request_data_send(1, 1, log_id, ofs, count)
    got = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = gcs.wait("LOG_DATA", max(deadline - time.monotonic(), 0.01))
        if m is None:
            break
        got.append(m)
        if m.count < 90 or sum(g.count for g in got) >= count:
            break
    return got


def test_list_gives_each_log_with_its_id_count_time_and_size(rig):
    entries = _list(rig.gcs, n=2)
    assert [(e.id, e.num_logs, e.last_log_num, e.time_utc, e.size) for e in entries] == [
        (0, 2, 1, 1735732800, 1000), (1, 2, 1, 1735733100, 5000)]
    assert [(e.id, e.last_log_num) for e in _list(rig.gcs, 1, 1, n=1)] == [(1, 1)]  # a range, as PX4 clamps it
    assert [e.id for e in _list(rig.gcs, 5, 9, n=1)] == [1]  # past the end: the last one


def test_no_logs_is_one_entry_saying_none(rig):
    rig.stub.logs = []
    (e,) = _list(rig.gcs)
    assert (e.id, e.num_logs, e.last_log_num, e.size) == (0, 0, 0, 0)  # MAVSDK: "no logs", QGC: an empty table


def _download(gcs, log_id, size, tries=20):
    """The log's bytes, asking again for the ranges a busy machine dropped (as MAVSDK and QGroundControl do)."""
    chunks: dict[int, bytes] = {}
    for _ in range(tries):
        missing = [o for o in range(0, size, 90) if o not in chunks]
        if not missing:
            break
        first = missing[0]
        last = next((o for o in missing if o - first != 90 * missing.index(o)), None)
        count = (last - first) if last is not None else size - first
        for m in _data(gcs, log_id, first, count):
            assert m.id == log_id and m.ofs % 90 == 0 and (m.count == 90 or m.ofs + m.count == size)
            chunks[m.ofs] = bytes(m.data[:m.count])
    return b"".join(chunks[o] for o in sorted(chunks))


def test_download_is_the_bytes_in_90_byte_chunks_and_the_last_one_short(rig):
    data = bytes(random.Random(3).randrange(256) for _ in range(150_001))  # more than one zenoh batch
    rig.stub.logs[1] = (rig.stub.logs[1][0], rig.stub.logs[1][1], data)
    _list(rig.gcs, n=2)
    assert _download(rig.gcs, 1, len(data)) == data
    assert all(r.count <= 32768 for r in rig.stub.log_requests)  # fetched from the controller in blocks
    small = _data(rig.gcs, 0, 0, 1000)
    assert [g.ofs for g in small] == list(range(0, 1000, 90)) and small[-1].count == 1000 % 90
    assert b"".join(bytes(g.data[:g.count]) for g in small) == rig.stub.logs[0][2]
    part = _data(rig.gcs, 1, 900, 200)  # a range in the middle, as MAVSDK asks again for what it missed
    assert b"".join(bytes(g.data[:g.count]) for g in part) == data[900:1100]


def test_a_request_at_or_past_the_end_is_one_empty_log_data(rig):
    _list(rig.gcs, n=2)
    (m,) = _data(rig.gcs, 0, 1000, 90)
    assert (m.id, m.ofs, m.count) == (0, 1000, 0)
    assert not rig.gcs.collect(0.5, "LOG_DATA")


def test_data_without_a_list_or_for_an_unknown_id_is_ignored_as_px4_does(rig):
    assert _data(rig.gcs, 0, 0, 90, timeout=1.0) == []  # no LOG_REQUEST_LIST yet
    _list(rig.gcs, n=2)
    assert _data(rig.gcs, 7, 0, 90, timeout=1.0) == []
    assert rig.stub.log_requests == []


def test_request_end_stops_the_transfer_and_forgets_the_list(rig):
    _list(rig.gcs, n=2)
    rig.stub.logs[1] = (rig.stub.logs[1][0], rig.stub.logs[1][1], bytes(200_000))
    _list(rig.gcs, n=2)
    rig.gcs.mav.log_request_data_send(1, 1, 1, 0, 200_000)
    assert rig.gcs.wait("LOG_DATA", 3.0) is not None
    rig.gcs.mav.log_request_end_send(1, 1)
    time.sleep(0.3)
    rig.gcs.drain()
    assert not rig.gcs.collect(0.5, "LOG_DATA")
    assert _data(rig.gcs, 0, 0, 90, timeout=1.0) == []  # the list is gone: ask for it again first


def test_erase_asks_the_controller_and_the_list_is_then_empty(rig):
    _list(rig.gcs, n=2)
    rig.gcs.mav.log_erase_send(1, 1)
    deadline = time.monotonic() + 3.0
    while rig.stub.log_erases == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert rig.stub.log_erases == 1
    (e,) = _list(rig.gcs)
    assert e.num_logs == 0


def test_a_log_the_controller_no_longer_has_ends_the_download_with_a_warning(rig):
    _list(rig.gcs, n=2)
    rig.stub.logs = rig.stub.logs[:1]  # log 1 went away after the listing
    since = len(rig.gcs.seen.statustext)
    assert _data(rig.gcs, 1, 0, 500, timeout=1.5) == []
    assert rig.gcs.wait_text("log download", 3.0, since=since)
