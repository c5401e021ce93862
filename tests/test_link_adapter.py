"""link.adapter: the dispatch table, the UDP endpoint under bad input, its tlog, its modes, FTP, signing, CLI errors."""

from __future__ import annotations

import json
import random
import socket
import subprocess
import sys
import time

import pytest
from link_harness import REPO, LinkRig, handled_message_ids, process, valid_frame
from sitl.runtime.process import child_env  # noqa: E402
from pymavlink.dialects.v20 import common as M

from controller.transport.ports import free_udp_port
from link.adapter import Adapter
from link.config import Endpoint, LinkConfig
from link.gcs import GroundStation


def fuzz_datagrams(rng: random.Random, n: int):
    ids = sorted(M.mavlink_map)
    ours = handled_message_ids()
    for i in range(n):
        kind = rng.random()
        if kind < 0.15:
            yield rng.randbytes(rng.randrange(1, 300))  # garbage
        elif kind < 0.25:
            f = valid_frame(rng, rng.choice(ours))
            yield f[: rng.randrange(1, len(f))]  # truncated
        elif kind < 0.35:
            f = bytearray(valid_frame(rng, rng.choice(ours)))
            f[-1] ^= 0x5A  # bad CRC
            yield bytes(f)
        elif kind < 0.40:
            yield bytes([0xFD, 4, 0, 0, 0, 255, 190, 0x34, 0x12, 0x00]) + rng.randbytes(6)  # unknown id
        elif kind < 0.85:
            yield valid_frame(rng, rng.choice(ours))
        else:
            yield valid_frame(rng, rng.choice(ids))


def test_dispatch_table_has_one_handler_per_message_named_after_it():
    a = Adapter(LinkConfig(mavlink=Endpoint("udpin", "127.0.0.1", 0)))
    try:
        table = a.dispatch_table()
        assert set(table) == {
            "HEARTBEAT", "PING", "TIMESYNC", "COMMAND_LONG", "COMMAND_INT", "PARAM_REQUEST_LIST",
            "PARAM_REQUEST_READ", "PARAM_SET", "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK",
            "MISSION_REQUEST_LIST", "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_CLEAR_ALL",
            "MISSION_WRITE_PARTIAL_LIST", "MISSION_SET_CURRENT", "REQUEST_DATA_STREAM", "FILE_TRANSFER_PROTOCOL",
            "SET_MODE", "SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "SET_ATTITUDE_TARGET",
            "MANUAL_CONTROL", "FOLLOW_TARGET", "LOG_REQUEST_LIST", "LOG_REQUEST_DATA", "LOG_REQUEST_END", "LOG_ERASE"}
        for name, handler in table.items():
            assert name in {cls.msgname for cls in M.mavlink_map.values()}, name
            assert handler.__name__ == "handle_" + name.lower(), (name, handler)
            assert handler.__self__ is not a  # a protocol part's, not the adapter's
    finally:
        a.close()


def test_in_process_fuzz_never_raises_in_a_handler():
    a = Adapter(LinkConfig(mavlink=Endpoint("udpin", "127.0.0.1", 0)))
    try:
        rng = random.Random(7)
        for data in fuzz_datagrams(rng, 20000):
            a.handle_datagram(data, ("127.0.0.1", rng.choice([9000, 9001, 9002])))
            a.service(time.monotonic())
        st = a.stats
        assert st.handler_errors == 0, st
        assert st.foreign_target < st.messages / 2
        assert st.messages > 10000 and st.bad_frames > 1000 and st.unknown_ids > 500
        assert len(a.peers) <= 8
    finally:
        a.close()


def test_flood_of_bad_input_over_udp_keeps_telemetry_and_answers_afterwards(tmp_path):
    r = LinkRig(tmp_path)
    try:
        host, port = r.link_address()
        assert host == "127.0.0.1"  # loopback unless told otherwise
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        rng = random.Random(3)
        frames = list(fuzz_datagrams(rng, 20000))
        r.gcs.drain()
        t0 = time.monotonic()
        hb = 0
        for i, f in enumerate(frames):
            try:
                s.sendto(f, (host, port))
            except OSError:
                pass
            if i % 500 == 0:
                hb += sum(m.get_type() == "HEARTBEAT" for m in r.gcs.drain())
        dt = time.monotonic() - t0
        hb += len(r.gcs.collect(1.5, "HEARTBEAT"))
        assert r.proc.alive
        assert hb >= int(dt + 1.5) - 1  # 1 Hz heartbeat kept through the flood
        ack = r.gcs.command_long(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED
        assert r.gcs.wait("AUTOPILOT_VERSION", 3.0) is not None
        assert "Traceback" not in r.log_text()
    finally:
        r.close()


def test_ftp_gets_a_nak(tmp_path):
    r = LinkRig(tmp_path)
    try:
        payload = [0] * 251
        payload[0], payload[3], payload[4] = 7, 4, 0  # seq 7, OpenFileRO
        r.gcs.mav.file_transfer_protocol_send(0, 1, 1, payload)
        m = r.gcs.wait("FILE_TRANSFER_PROTOCOL", 2.0)
        assert m is not None and m.payload[3] == 129 and m.payload[5] == 4  # NAK of OpenFileRO
        assert m.payload[0] == 8 and m.target_system == 255
    finally:
        r.close()


def test_tlog_records_both_directions_and_mavlogdump_reads_it(tmp_path):
    r = LinkRig(tmp_path)
    try:
        assert r.gcs.param_list(timeout=0.5, retries=0) == []  # no controller: no parameters
        assert r.gcs.download() == []
        time.sleep(1.5)  # the tlog flushes once a second
    finally:
        r.close()
    e = child_env()
    e["MAVLINK20"] = "1"
    out = subprocess.run(["mavlogdump.py", "--format", "json", str(r.tlog)], capture_output=True, text=True,
                         env=e, timeout=60)
    msgs = [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]
    types = {m["meta"]["type"] for m in msgs}
    assert {"HEARTBEAT", "MISSION_COUNT", "STATUSTEXT"} <= types  # out
    assert {"MISSION_REQUEST_LIST", "PARAM_REQUEST_LIST"} <= types  # in


def test_listen_mode_answers_whoever_talks(tmp_path):
    port = free_udp_port()
    with process(["-m", "link", "--listen-port", str(port)], tmp_path / "link.log") as p:
        with GroundStation(f"udpout:127.0.0.1:{port}") as gcs:
            gcs.wait_heartbeat(20.0)  # sending our heartbeats until it answers
            assert p.alive


def _passphrase_key(tmp_path):
    key = tmp_path / "key.txt"
    key.write_text("correct-horse-battery-staple\n")
    return key


def test_signing_refuses_unsigned_and_wrongly_signed_and_signs_everything(tmp_path):
    import hashlib

    keyfile = _passphrase_key(tmp_path)
    secret = hashlib.sha256(b"correct-horse-battery-staple").digest()
    r = LinkRig(tmp_path, "--signing-key", str(keyfile))
    try:
        r.gcs.setup_signing(secret, sign_outgoing=False)
        hb = r.gcs.wait("HEARTBEAT", 3.0)
        assert hb is not None and hb._signed
        # Unsigned command: refused, no ack.
        r.gcs.mav.signing.sign_outgoing = False
        version = M.MAVLINK_MSG_ID_AUTOPILOT_VERSION
        assert r.gcs.command_long(M.MAV_CMD_REQUEST_MESSAGE, version, tries=1, timeout=1.5) is None
        # Wrong key: refused.
        r.gcs.setup_signing(hashlib.sha256(b"wrong").digest(), sign_outgoing=True)
        assert r.gcs.command_long(M.MAV_CMD_REQUEST_MESSAGE, version, tries=1, timeout=1.5) is None
        # Right key: answered.
        r.gcs.setup_signing(secret, sign_outgoing=True)
        ack = r.gcs.command_long(M.MAV_CMD_REQUEST_MESSAGE, version)
        assert ack is not None and ack._signed and ack.result == M.MAV_RESULT_ACCEPTED
        assert "refused unsigned" in r.log_text()
    finally:
        r.close()


@pytest.mark.parametrize("args, text", [
    (["--home", "200,0,0"], "latitude"),
    (["--mavlink", "tcp:127.0.0.1:5760"], "udpin"),
    (["--out", "nowhere"], "HOST:PORT"),
    (["--signing-key", "/nonexistent/key"], "not found"),
])
def test_bad_arguments_give_one_line_and_status_2(args, text):
    out = subprocess.run([sys.executable, "-m", "link", *args], capture_output=True, text=True, env=child_env(),
                         cwd=REPO, timeout=60)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and text in lines[0] and "Traceback" not in out.stderr


def test_port_in_use_is_one_line(tmp_path):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    try:
        out = subprocess.run([sys.executable, "-m", "link", "--listen-port", str(s.getsockname()[1])],
                             capture_output=True, text=True, env=child_env(), cwd=REPO, timeout=60)
    finally:
        s.close()
    assert out.returncode == 2 and "cannot bind" in out.stderr and "Traceback" not in out.stderr
