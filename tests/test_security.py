"""Security against real processes: replayed frames, intruders on zenoh, amplification.

- MAVLink signing (``python -m link --signing-key``): a ground station's
  signed ARM, captured and sent again byte for byte 2 s later from another
  UDP port, and again from its own port, is refused (the vehicle stays
  disarmed), counted and logged once; a frame of a new stream a minute behind
  the vehicle's clock is refused (half a minute behind is answered); a sender
  of unsigned frames, of known or unknown ids, is neither answered nor fed
  telemetry; the adapter killed and restarted with the same key and state
  folder still refuses the old frames.
- Zenoh: intruder processes (tests/zenoh_intruder.py) against the real stack,
  without the run's credential (cannot connect) and with the observer's or the
  adapter's password (connect, hear every state, answer each with a command
  for that step, claim the controller's token): the simulator's record shows
  that not one of their commands reached the plant. Against an adapter, one
  with the simulator's password answering every request: the requests are all
  answered by the controller. A credential file other users can read is
  refused.
- Amplification: one PARAM_REQUEST_LIST from an unknown address, for a table
  of 1,000 parameters: nothing reaches any other socket (peers, the ground
  station, bystanders), the answer stays within ``ANSWER_MAX_BYTES``, a burst
  of them within the address's budget; a peer's SET_MESSAGE_INTERVAL changes
  its own telemetry only.
"""

from __future__ import annotations

import collections
import json
import os
import re
import socket
import stat
import subprocess
import sys
import time

import pytest
from link_harness import (REPO, LinkRig, alive, credential, ground_station, never_armed, stack,
                          wait_ready)
from sitl.runtime.process import child_env  # noqa: E402
from link_harness import signed_stack as signed_stack_of
from pymavlink.dialects.v20 import common as M

from link.endpoints import ANSWER_MAX_BYTES, PEER_BURST_BYTES, PEER_RATE_BPS
from link.signing import passphrase_to_key
from link.signing_state import TICKS_PER_S, state_file_name, timestamp_now

pytestmark = pytest.mark.faults

PASSPHRASE = "issue-15 replay passphrase"
KEY = passphrase_to_key(PASSPHRASE)
ARMED = M.MAV_MODE_FLAG_SAFETY_ARMED
INTRUDER = REPO / "tests" / "zenoh_intruder.py"
MARKER_THRUST = 7.7770001  # tests/zenoh_intruder.py's


# ------------------------------------------------------------------ helpers
def signed(msg, *, link_id: int, timestamp: int, sysid: int = 255, compid: int = 190) -> bytes:
    """``msg`` as a frame signed with the key, on stream ``(link_id, sysid, compid)`` at ``timestamp``."""
    mav = M.MAVLink(None, sysid, compid)
    mav.signing.secret_key = KEY
    mav.signing.sign_outgoing = True
    mav.signing.link_id = link_id
    mav.signing.timestamp = timestamp
    return bytes(msg.pack(mav))


def arm_message(arm: bool = True):
    return M.MAVLink_command_long_message(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0 if arm else 0.0,
                                          0, 0, 0, 0, 0, 0)


def request_version_message():
    return M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0,
                                          M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)


def udp_socket() -> socket.socket:
    k = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    k.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * 1024 * 1024)  # a burst of answers must not overflow it
    k.bind(("127.0.0.1", 0))
    k.setblocking(False)
    return k


def received(k: socket.socket, seconds: float, key: bytes | None = None) -> list:
    """The messages ``k`` receives in the next ``seconds`` s (frames verified with ``key`` when given)."""
    parser = M.MAVLink(None)
    parser.robust_parsing = True
    if key is not None:
        parser.signing.secret_key = key
        parser.signing.allow_unsigned_callback = lambda mav, mid: False
    out = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            data = k.recv(65535)
        except BlockingIOError:
            time.sleep(0.01)
            continue
        out += [m for m in (parser.parse_buffer(data) or []) if m.get_type() != "BAD_DATA"]
        parser.buf, parser.buf_index = bytearray(), 0
    return out


def raw_bytes(k: socket.socket, seconds: float) -> list[bytes]:
    """The datagrams ``k`` has received, and receives in the next ``seconds`` s."""
    out = []
    deadline = time.monotonic() + seconds
    while True:
        try:
            out.append(k.recv(65535))
            continue
        except BlockingIOError:
            pass
        if time.monotonic() >= deadline:
            return out
        time.sleep(0.01)


def wait_armed(gcs, want: bool, within: float = 6.0) -> bool:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        hb = gcs.wait("HEARTBEAT", 2.0)
        if hb is not None and bool(hb.base_mode & ARMED) == want:
            return True
    return False


# ------------------------------------------------------------ MAVLink signing
@pytest.fixture(scope="module")
def signed_stack(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("replay")
    with signed_stack_of(tmp, PASSPHRASE, "--state-dir", str(tmp / "state")) as s:
        s.state_dir = tmp / "state"
        s.sent = []  # (message, frame as it went out) of everything the ground station sends
        s.gcs.mav.set_send_callback(lambda m: s.sent.append((m, bytes(m.get_msgbuf()))))
        yield s


def _arm_frames(s) -> tuple[bytes, bytes]:
    """Arm and disarm from the ground station (signed); the two frames as they went on the wire."""
    gcs = s.gcs
    s.sent.clear()
    ack = gcs.arm(timeout=5.0)
    assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED
    assert wait_armed(gcs, True)
    ack = gcs.disarm(timeout=5.0)
    assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED
    assert wait_armed(gcs, False)
    arms = [f for m, f in s.sent if m.get_type() == "COMMAND_LONG" and m.command == M.MAV_CMD_COMPONENT_ARM_DISARM]
    return arms[0], arms[-1]


def _lines(s, pattern: str) -> list[str]:
    return [ln for ln in s.log("link").splitlines() if re.search(pattern, ln)]


def _quiet_log(s, pattern: str, period: float = 5.2) -> None:
    """Wait until the adapter may log ``pattern`` again (its log: one line per reason every 5 s)."""
    last = _lines(s, pattern)
    if last:
        time.sleep(period)


def _replay(s, send) -> tuple[list[str], bytes]:
    """Arm and disarm, wait 2 s, ``send(arm frame)`` again: (the new refusal lines, the frame)."""
    arm, _ = _arm_frames(s)
    time.sleep(2.0)
    _quiet_log(s, "refused replayed")
    before = len(_lines(s, "refused replayed"))
    send(arm)
    assert never_armed(s.gcs, 3.0)  # the vehicle does not arm again
    return _lines(s, "refused replayed")[before:], arm


def test_replayed_arm_from_another_port_refused_counted_logged_once(signed_stack):
    s = signed_stack
    replayer = udp_socket()
    port = replayer.getsockname()[1]
    try:
        new, arm = _replay(s, lambda f: replayer.sendto(f, s.link_address()))
        answered = raw_bytes(replayer, 0.5)
    finally:
        replayer.close()
    print(f"\nreplay from another port: {new}")
    assert answered == []  # the replayer is neither answered nor made a peer
    assert len(new) == 1  # logged once
    assert f"from 127.0.0.1:{port}: stream (link {arm[-13]}, system 255, component 190)" in new[0], new
    assert re.search(r"\(\d+ replays? refused\)", new[0])  # counted


def test_replayed_arm_from_the_same_port_refused(signed_stack):
    s = signed_stack
    count0 = max([int(m) for m in re.findall(r"\((\d+) replays? refused\)", s.log("link"))] or [0])
    new, _ = _replay(s, s.gcs.conn.write)  # from the ground station's own socket
    print(f"\nreplay from the same port: {new}")
    assert len(new) == 1 and f"127.0.0.1:{s.gcs_port}:" in new[0]
    assert f"({count0 + 1} replays refused)" in new[0]


def test_new_stream_a_minute_behind_refused_half_a_minute_answered(signed_stack):
    s = signed_stack
    addr = s.link_address()
    old = signed(arm_message(), link_id=7, timestamp=timestamp_now() - 61 * TICKS_PER_S)
    recent = signed(request_version_message(), link_id=8, timestamp=timestamp_now() - 30 * TICKS_PER_S)
    k = udp_socket()
    try:
        k.sendto(old, addr)
        assert never_armed(s.gcs, 3.0)
        assert received(k, 0.5) == []
        k.sendto(recent, addr)
        got = received(k, 3.0, KEY)
    finally:
        k.close()
    line = _lines(s, r"new stream \(link 7, system 255, component 190\)")
    print(f"\nnew streams: {line}; answers to the one 30 s behind: {sorted({m.get_type() for m in got})}")
    assert line and re.search(r"6\d\.\d s behind the vehicle's clock", line[0])
    acks = [m for m in got if m.get_type() == "COMMAND_ACK" and m.command == M.MAV_CMD_REQUEST_MESSAGE]
    assert acks and acks[0].result == M.MAV_RESULT_ACCEPTED and acks[0]._signed
    assert any(m.get_type() == "AUTOPILOT_VERSION" for m in got)


def test_unsigned_senders_get_nothing_signed_ones_get_telemetry(signed_stack):
    s = signed_stack
    addr = s.link_address()
    mav = M.MAVLink(None, 250, 190)
    unsigned = [mav.heartbeat_encode(6, 8, 0, 0, 4).pack(mav), request_version_message().pack(mav),
                bytes([0xFD, 4, 0, 0, 0, 250, 190, 0x34, 0x12, 0x00]) + bytes(6)]  # an id no dialect has
    forged = bytearray(signed(mav.heartbeat_encode(6, 8, 0, 0, 4), link_id=3, timestamp=timestamp_now()))
    forged[-1] ^= 0xFF  # a signature that does not match
    a, b = udp_socket(), udp_socket()
    try:
        for f in unsigned + [bytes(forged)]:
            a.sendto(f, addr)
        b.sendto(signed(mav.heartbeat_encode(6, 8, 0, 0, 4), link_id=9, timestamp=timestamp_now()), addr)
        got_a = raw_bytes(a, 2.5)
        got_b = received(b, 2.5, KEY)
    finally:
        a.close()
        b.close()
    print(f"\nunsigned sender got {len(got_a)} datagrams; signed sender {len(got_b)} messages")
    assert got_a == []
    assert any(m.get_type() == "HEARTBEAT" and m._signed for m in got_b)


def test_restarted_with_the_same_key_and_state_folder_still_refuses_old_frames(signed_stack):
    s = signed_stack
    arm, disarm = _arm_frames(s)
    s.sent.clear()
    ack = s.gcs.command_long(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, timeout=5.0)
    assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED
    request = [f for m, f in s.sent if m.get_type() == "COMMAND_LONG"][-1]
    state = s.state_dir / state_file_name("1", 1)
    time.sleep(0.5)
    s.kill("link")  # SIGKILL: no goodbye, nothing flushed at exit
    s.start("link")
    assert s.gcs.wait_heartbeat(60.0, ready=True, check=alive(s.procs["link"])) is not None
    restored = re.search(r"signing: (\d+) streams? and the clock restored", s.log("link"))
    k = udp_socket()
    try:
        for f in (arm, disarm, request):
            k.sendto(f, s.link_address())
        assert never_armed(s.gcs, 3.0)
        answered = raw_bytes(k, 0.5)
    finally:
        k.close()
    log = s.log("link").split("signing:")[-1]
    print(f"\nafter the restart: {restored.group(0) if restored else None}; "
          f"{len(re.findall('refused replayed', log))} refusal lines")
    assert restored and int(restored.group(1)) >= 1
    assert answered == []
    assert "refused replayed signed frame" in log
    assert stat.S_IMODE(state.stat().st_mode) == 0o600
    ack = s.gcs.command_long(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, timeout=5.0)
    assert ack is not None and ack._signed and ack.result == M.MAV_RESULT_ACCEPTED  # the key holder goes on


# ------------------------------------------------------------------ zenoh
def intruder(endpoints, cred: str, role: str = "observer", seconds: float = 4.0, answer: bool = False) -> dict:
    args = [sys.executable, str(INTRUDER), "--credential", cred, "--role", role, "--seconds", str(seconds)]
    for ep in endpoints:
        args += ["--connect", ep]
    if answer:
        args.append("--answer")
    out = subprocess.run(args, capture_output=True, text=True, env=child_env(), cwd=str(REPO), timeout=seconds + 60)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_intruders_commands_never_reach_the_plant(tmp_path):
    record = tmp_path / "record.csv"
    results = {}
    with stack(tmp_path, speed=1.0, sim_args=("--record", str(record))) as s:
        gcs = ground_station(s.gcs_port)
        try:
            wait_ready(gcs, s.procs["link"])
            eps = (s.topo.sim_endpoint, s.topo.controller_endpoint, s.topo.sim_socket_endpoint)
            for case, cred, role in (("no credential", "none", "observer"),
                                     ("observer's password", str(s.cred.path), "observer"),
                                     ("adapter's password", str(s.cred.path), "link")):
                results[case] = intruder(eps, cred, role)
            hb = gcs.wait("HEARTBEAT", 3.0)
            assert hb is not None and hb.system_status == M.MAV_STATE_STANDBY  # the controller still flies it
        finally:
            gcs.close()
    rows = [ln.split(",") for ln in record.read_text().splitlines()[1:]]
    hit = [r for r in rows if abs(float(r[18]) - MARKER_THRUST) < 1e-9]
    print(f"\nintruders: {results}; plant record: {len(rows)} control periods, {len(hit)} with an intruder's command")
    assert results["no credential"]["peers"] == 0 and results["no credential"]["states_seen"] == 0
    for case in ("observer's password", "adapter's password"):
        assert results[case]["peers"] >= 2 and results[case]["states_seen"] > 100, results[case]  # it was there
    assert len(rows) > 1000 and hit == []
    assert "intruder" not in s.log("sim") + s.log("controller")


def test_only_the_controller_answers_the_adapters_requests(tmp_path):
    r = LinkRig(tmp_path, stub=True)
    try:
        ep = f"tcp/127.0.0.1:{r.zenoh_port}"
        outsider = intruder([ep], "none", seconds=2.0, answer=True)
        proc = subprocess.Popen([sys.executable, str(INTRUDER), "--credential", str(r.cred.path), "--role", "sim",
                                 "--connect", ep, "--seconds", "8", "--answer"], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, env=child_env(), cwd=str(REPO))
        try:
            time.sleep(3.0)  # connected and its queryable declared
            n0 = len(r.stub.commands)
            acks = [r.gcs.command_long(M.MAV_CMD_NAV_LAND, timeout=3.0) for _ in range(5)]
            out, err = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        insider = json.loads(out.strip().splitlines()[-1])
        texts = [m.text for m in r.gcs.drain() if m.get_type() == "STATUSTEXT"]
    finally:
        r.close()
    print(f"\nrequests: outsider {outsider}, simulator's password {insider}; "
          f"{sum(a is not None for a in acks)} of 5 answered by the controller")
    assert outsider["peers"] == 0
    assert insider["peers"] >= 1 and insider["queries_answered"] == 0
    assert all(a is not None and a.result == M.MAV_RESULT_ACCEPTED for a in acks)
    assert len(r.stub.commands) - n0 == 5
    assert not any("intruder" in t for t in texts)


def test_a_credential_other_users_can_read_is_refused(tmp_path):
    cred = credential(tmp_path)
    os.chmod(cred.path, 0o644)
    for module in ("sitl", "controller", "link"):
        out = subprocess.run([sys.executable, "-m", module, "--zenoh-credential", str(cred.path),
                              "--listen" if module == "sitl" else "--connect", "tcp/127.0.0.1:1"],
                             capture_output=True, text=True, env=child_env(), cwd=str(REPO), timeout=120)
        lines = out.stderr.strip().splitlines()
        assert out.returncode == 2, (module, out.stderr)
        assert len(lines) == 1 and "chmod 600" in lines[0] and "Traceback" not in out.stderr, (module, lines)


# ------------------------------------------------------------------ amplification
def test_param_list_from_an_unknown_address_reaches_no_other_socket_and_is_bounded(tmp_path):
    r = LinkRig(tmp_path, stub=True)
    socks = []
    try:
        r.stub.add_params({f"BIG_{i:04d}": (float(i), -1e9, 1e9, "") for i in range(1000)})  # ~37 kB of answer
        addr = r.link_address()
        peers = [udp_socket() for _ in range(3)]
        bystanders = [udp_socket() for _ in range(2)]
        asker = udp_socket()
        socks = peers + bystanders + [asker]
        mav = M.MAVLink(None, 240, 190)
        for p in peers:  # remembered: they get telemetry from now on
            p.sendto(mav.heartbeat_encode(6, 8, 0, 0, 4).pack(mav), addr)
        time.sleep(1.0)
        for k in socks:
            raw_bytes(k, 0.0)
        r.gcs.drain()
        asker.sendto(mav.param_request_list_encode(1, 1).pack(mav), addr)
        t0 = time.monotonic()
        got = {id(k): [] for k in socks}
        gcs_msgs = []
        while time.monotonic() - t0 < 3.0:
            for k in socks:
                got[id(k)] += raw_bytes(k, 0.0)
            gcs_msgs += r.gcs.drain()
            time.sleep(0.02)

        def param_bytes(k) -> tuple[int, int]:
            frames = [d for d in got[id(k)] if d[7] | d[8] << 8 | d[9] << 16 == M.MAVLINK_MSG_ID_PARAM_VALUE]
            return len(frames), sum(map(len, frames))

        n_asked, bytes_asked = param_bytes(asker)
        # a burst: ten more lists at once, rate-limited for this address
        t1 = time.monotonic()
        for _ in range(10):
            asker.sendto(mav.param_request_list_encode(1, 1).pack(mav), addr)
        burst = []
        while time.monotonic() - t1 < 2.0:
            burst += raw_bytes(asker, 0.05)
        burst_bytes = sum(len(d) for d in burst if d[7] | d[8] << 8 | d[9] << 16 == M.MAVLINK_MSG_ID_PARAM_VALUE)
        elapsed = time.monotonic() - t1
    finally:
        for k in socks:
            k.close()
        r.close()
    others = {f"peer {i}": param_bytes(p) for i, p in enumerate(peers)}
    print(f"\namplification: one PARAM_REQUEST_LIST ({len(mav.param_request_list_encode(1, 1).pack(mav))} B) for a "
          f"table of {3 + 1000}: {n_asked} PARAM_VALUE, {bytes_asked} B to the asker (bound {ANSWER_MAX_BYTES}); "
          f"other peers {others}, ground station {sum(m.get_type() == 'PARAM_VALUE' for m in gcs_msgs)}, "
          f"bystanders {[len(got[id(b)]) for b in bystanders]} datagrams; then 10 at once: {burst_bytes} B in "
          f"{elapsed:.1f} s (budget {PEER_BURST_BYTES} + {PEER_RATE_BPS:g}/s)")
    assert 0 < bytes_asked <= ANSWER_MAX_BYTES and n_asked < 1003
    assert all(v == (0, 0) for v in others.values())
    assert not any(m.get_type() == "PARAM_VALUE" for m in gcs_msgs)
    assert all(got[id(b)] == [] for b in bystanders)  # never talked: nothing at all
    assert all(any(d[7] == M.MAVLINK_MSG_ID_HEARTBEAT for d in got[id(p)]) for p in peers)  # yet peers are fed
    assert burst_bytes <= PEER_BURST_BYTES + PEER_RATE_BPS * elapsed
    seqs = [m.get_seq() for m in gcs_msgs if m.get_srcSystem() == 1]
    assert seqs and all((b - a) % 256 == 1 for a, b in zip(seqs, seqs[1:]))  # its link: no gap in the sequence


def test_a_peers_message_interval_changes_its_own_telemetry_only(tmp_path):
    r = LinkRig(tmp_path)
    k = udp_socket()
    try:
        addr = r.link_address()
        mav = M.MAVLink(None, 240, 190)
        k.sendto(mav.heartbeat_encode(6, 8, 0, 0, 4).pack(mav), addr)
        for msg_id, us in ((M.MAVLINK_MSG_ID_HEARTBEAT, 100_000), (M.MAVLINK_MSG_ID_SYS_STATUS, -1)):
            k.sendto(mav.command_long_encode(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, us, 0, 0, 0, 0, 0)
                     .pack(mav), addr)
        acks = [m for m in received(k, 1.0) if m.get_type() == "COMMAND_ACK"]
        r.gcs.drain()
        t0 = time.monotonic()
        mine = collections.Counter(m.get_type() for m in received(k, 3.0))
        theirs = collections.Counter(m.get_type() for m in r.gcs.collect(max(0.5, 3.0 - (time.monotonic() - t0))))
    finally:
        k.close()
        r.close()
    print(f"\nper-link rates: the asker got {mine['HEARTBEAT']} HEARTBEAT, {mine['SYS_STATUS']} SYS_STATUS in 3 s; "
          f"the ground station {theirs['HEARTBEAT']}, {theirs['SYS_STATUS']}")
    assert len(acks) == 2 and all(a.result == M.MAV_RESULT_ACCEPTED for a in acks)
    assert mine["HEARTBEAT"] >= 20 and mine["SYS_STATUS"] == 0
    assert theirs["HEARTBEAT"] <= 4 and theirs["SYS_STATUS"] >= 1
