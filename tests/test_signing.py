"""link.signing and ``python -m link --signing-key FILE`` with real processes.

The key rule is MAVProxy's (sha256 of the passphrase). With a key the
adapter signs everything it sends; a COMMAND_LONG that is unsigned or signed
with another key gets no COMMAND_ACK and has no effect (the vehicle stays
disarmed), and the adapter logs the refusal. Shown with pymavlink clients
and with unmodified MAVProxy reading its ``~/.mavproxy/signing.keys``.
"""

from __future__ import annotations

import re
import time

import pytest
from link_harness import MAVProxy, ground_station, never_armed
from link_harness import signed_stack as signed_stack_of
from pymavlink.dialects.v20 import common as M

from link.signing import SigningKeyError, key_from_bytes, load_signing_key, passphrase_to_key

pytestmark = pytest.mark.faults

PASSPHRASE = "vtol-sitl-test-passphrase"
ARMED = M.MAV_MODE_FLAG_SAFETY_ARMED


# ---------------------------------------------------------------- key rule
def test_key_is_mavproxys_passphrase_rule():
    from MAVProxy.modules.mavproxy_signing import SigningModule

    for phrase in (PASSPHRASE, "x", "correct-horse"):
        assert passphrase_to_key(phrase) == SigningModule.passphrase_to_key(None, phrase)
    assert len(passphrase_to_key("x")) == 32 and passphrase_to_key("a") != passphrase_to_key("b")


def test_key_file_forms(tmp_path):
    f = tmp_path / "k"
    f.write_text(PASSPHRASE + "\n")
    assert load_signing_key(f) == passphrase_to_key(PASSPHRASE)
    f.write_text("ab" * 32)
    assert load_signing_key(f) == bytes([0xAB] * 32)
    raw = bytes(range(32))
    f.write_bytes(raw)
    assert load_signing_key(f) == raw
    assert key_from_bytes(b"A" * 32) == passphrase_to_key("A" * 32)  # a 32-letter text is a passphrase
    f.write_text("two words\n")
    assert load_signing_key(f) == passphrase_to_key("two words")
    for bad in (b"", b"  \n"):
        f.write_bytes(bad)
        with pytest.raises(SigningKeyError):
            load_signing_key(f)
    with pytest.raises(SigningKeyError, match="not found"):
        load_signing_key(tmp_path / "missing")


# ------------------------------------------------------- real processes
@pytest.fixture(scope="module")
def signed_stack(tmp_path_factory):
    with signed_stack_of(tmp_path_factory.mktemp("signing"), PASSPHRASE) as s:
        yield s


def _armed(gcs, expect: bool = False, within: float = 3.0) -> bool:
    """Armed, as the HEARTBEATs of the next ``within`` s say: the first that shows ``expect``, else the last.

    (An accepted arm shows in the heartbeat up to two heartbeats later: the
    controller's status is decimated.)
    """
    gcs.drain()
    deadline = time.monotonic() + within
    last = None
    while time.monotonic() < deadline:
        hb = gcs.wait("HEARTBEAT", max(0.1, deadline - time.monotonic()))
        if hb is None:
            break
        last = bool(hb.base_mode & ARMED)
        if last == expect:
            return last
    assert last is not None, "no HEARTBEAT"
    return last


def _refusals(s) -> int:
    return len(re.findall(r"refused unsigned or badly signed", s.log("link")))


def test_everything_sent_is_signed(signed_stack):
    gcs = signed_stack.gcs
    gcs.drain()
    seen = {}
    deadline = time.monotonic() + 2.5
    while time.monotonic() < deadline:
        m = gcs.recv(0.2)
        if m is not None:
            seen.setdefault(m.get_type(), []).append(m._signed)
    assert {"HEARTBEAT", "ATTITUDE", "SYS_STATUS", "GLOBAL_POSITION_INT"} <= set(seen)
    assert all(all(v) for v in seen.values()), {k: v.count(False) for k, v in seen.items()}
    assert "refused unsigned" not in signed_stack.log("link")  # a signed client: nothing refused yet


@pytest.mark.parametrize("client", ["unsigned", "wrong key"])
def test_unsigned_or_wrongly_signed_command_is_refused_and_logged(signed_stack, client):
    gcs = signed_stack.gcs
    assert not _armed(gcs)
    if client == "unsigned":
        gcs.mav.signing.sign_outgoing = False
    else:
        gcs.setup_signing(passphrase_to_key("not the passphrase"), sign_outgoing=True)
    try:
        assert gcs.arm(tries=1) is None  # no COMMAND_ACK
    finally:
        gcs.setup_signing(passphrase_to_key(PASSPHRASE), sign_outgoing=True)
    assert never_armed(gcs)  # and no effect
    assert "refused unsigned or badly signed frame" in signed_stack.log("link")  # logged (rate-limited)


def test_signed_command_is_obeyed(signed_stack):
    gcs = signed_stack.gcs
    ack = gcs.arm(timeout=5.0)
    assert ack is not None and ack._signed and ack.result == M.MAV_RESULT_ACCEPTED
    assert _armed(gcs, expect=True)
    ack = gcs.disarm(timeout=5.0)
    assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED
    assert not _armed(gcs)


def test_mavproxy_with_and_without_the_key(signed_stack, tmp_path):
    """MAVProxy with the passphrase in signing.keys arms; without it or with another one it cannot."""
    s = signed_stack
    s.gcs.close()  # MAVProxy takes the ground-station port; the fixture's client comes back after
    try:
        results = {}
        for case, phrase in (("right", PASSPHRASE), ("wrong", "someone-else"), ("none", None)):
            home = tmp_path / case
            (home / ".mavproxy").mkdir(parents=True)
            if phrase is not None:
                (home / ".mavproxy" / "signing.keys").write_text(f"udpin:127.0.0.1:{s.gcs_port} {phrase}\n")
            before = _refusals(s)
            mp = MAVProxy(s.gcs_port, home, home)
            try:
                if case == "right":
                    mp.expect(r"Detected vehicle 1:1", 60)
                    mp.send("arm throttle")
                    mp.expect(r"COMPONENT_ARM_DISARM: ACCEPTED", 30)
                    mp.expect(r"^ARMED", 30)
                    mp.send("disarm")
                    mp.expect(r"COMPONENT_ARM_DISARM: ACCEPTED", 30)
                    mp.expect(r"^DISARMED", 30)
                else:
                    try:  # it may or may not show the vehicle (its own signature checks); it cannot command it
                        mp.expect(r"Detected vehicle 1:1", 15)
                    except AssertionError:
                        pass
                    mp.send("arm throttle")
                    with pytest.raises(AssertionError):
                        mp.expect(r"COMPONENT_ARM_DISARM: ACCEPTED|^ARMED", 6)
            finally:
                mp.close()
            time.sleep(1.0)
            results[case] = _refusals(s) - before
        print("adapter refusal log lines per MAVProxy case:", results)
        assert results["wrong"] > 0 or results["none"] > 0
    finally:
        s.gcs = ground_station(s.gcs_port)
        s.gcs.setup_signing(passphrase_to_key(PASSPHRASE), sign_outgoing=True)
    assert never_armed(s.gcs)
