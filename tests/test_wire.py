"""The wire schema: round trips, and every malformed payload rejected with WireError."""

import math
import struct

import numpy as np
import pytest

from controller.transport import wire
from controller.model.enums import Command, Severity
from controller.transport.wire import (
    CommandMsg,
    CommandRequest,
    EventMsg,
    MissionItem,
    MissionRequest,
    ParamOp,
    ParamReply,
    ParamRequest,
    Reply,
    SimStatusMsg,
    StateMsg,
    StatusMsg,
    WireError,
)
from controller.model.enums import ItemKind, Mode, Result, SimState
from controller.transport.keys import Keys


def _state():
    return StateMsg(7, 0.014, np.arange(16, dtype=float) * 0.5, True)


def _status():
    return StatusMsg(3, 1.5, Mode.MISSION, True, 42, 2, 1, np.arange(18.0), np.ones(3), -np.ones(3),
                     39.2, np.array([0.1, 0.2, 0.3]))


def _all_messages():
    return [
        _state(),
        CommandMsg(7, 0.014, 39.24, (0.01, -0.02, 0.0)),
        _status(),
        SimStatusMsg(1, 2.0, SimState.WAITING_CONTROLLER, 0.0, 12.5),
        EventMsg(Severity.WARNING, "sim", "controller lost: holding the plant"),
        CommandRequest(Command.TAKEOFF, False, 5.0),
        MissionRequest(9, (MissionItem(ItemKind.TAKEOFF, 1, (0, 0, -5)),
                           MissionItem(ItemKind.WAYPOINT, 2, (1.0, 2.0, -5.0), 0.0, 1.2, True)), 3.0),
        ParamRequest(ParamOp.SET, "WS_K2", 3.5),
        ParamReply(Result.ACCEPTED, (("WS_K2", 3.5), ("WS_K3", 2.0)), "ok"),
        Reply(Result.DENIED, "arming refused: in the air"),
        wire.ClockRequest(wire.ClockOp.RUN, 250, 0.0),
        wire.ClockReply(Result.ACCEPTED, 250, 0.5, True, np.arange(16, dtype=float) * 0.25, True, "standing"),
        wire.StatusRequest(),
        wire.FlushRequest(),
    ]


@pytest.mark.parametrize("msg", _all_messages(), ids=lambda m: type(m).__name__)
def test_round_trip(msg):
    buf = msg.encode()
    back = wire.decode(buf)
    assert type(back) is type(msg)
    assert back.encode() == buf


def test_state_round_trip_is_bit_exact():
    x = np.array([math.pi, -1e-300, 1e300] + [0.1 * i for i in range(13)])
    back = StateMsg.decode(StateMsg(1, 0.002, x, False).encode())
    assert back.x.tobytes() == x.tobytes()


@pytest.mark.parametrize("msg", _all_messages(), ids=lambda m: type(m).__name__)
def test_truncated_payload_rejected(msg):
    buf = msg.encode()
    for cut in (0, 3, len(buf) - 1):
        with pytest.raises(WireError):
            type(msg).decode(buf[:cut])


def test_bad_header_rejected():
    buf = _state().encode()
    with pytest.raises(WireError, match="magic"):
        StateMsg.decode(b"XX" + buf[2:])
    with pytest.raises(WireError, match="version"):
        StateMsg.decode(buf[:2] + bytes([wire.VERSION + 1]) + buf[3:])
    with pytest.raises(WireError, match="expected StateMsg"):
        StateMsg.decode(CommandMsg(1, 0.0, 1.0, (0, 0, 0)).encode())
    with pytest.raises(WireError, match="unknown message type"):
        wire.decode(buf[:3] + b"\xee" + buf[4:])


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_rejected(bad):
    x = np.zeros(16)
    x[9] = bad
    with pytest.raises(WireError, match="non-finite"):
        StateMsg.decode(StateMsg(1, 0.0, x, False).encode())
    with pytest.raises(WireError, match="non-finite"):
        CommandMsg.decode(CommandMsg(1, 0.0, bad, (0, 0, 0)).encode())
    with pytest.raises(WireError, match="non-finite"):
        ParamRequest.decode(ParamRequest(ParamOp.SET, "WS_K1", bad).encode())
    item = MissionItem(ItemKind.WAYPOINT, 1, (0.0, bad, -3.0))
    with pytest.raises(WireError, match="non-finite"):
        MissionRequest.decode(MissionRequest(1, (item,)).encode())


def test_unknown_enum_values_rejected():
    buf = bytearray(CommandRequest(Command.ARM).encode())
    buf[4] = 200
    with pytest.raises(WireError, match="unknown command"):
        CommandRequest.decode(bytes(buf))
    buf = bytearray(_status().encode())
    buf[4 + 16] = 99  # mode byte after seq (8) and t (8)
    with pytest.raises(WireError, match="unknown mode"):
        StatusMsg.decode(bytes(buf))


def test_mission_item_count_bounded():
    head = StateMsg._HEAD  # any header; replace its type with MissionRequest's
    buf = head[:3] + bytes([MissionRequest.TYPE]) + struct.pack("<IdH", 1, 2.0, wire.MAX_MISSION_ITEMS + 1)
    with pytest.raises(WireError, match="at most"):
        MissionRequest.decode(buf)
    with pytest.raises(WireError, match="does not match"):
        MissionRequest.decode(MissionRequest(1, (MissionItem(ItemKind.LAND, 0),)).encode() + b"\0")


def test_random_garbage_never_escapes_as_other_errors():
    rng = np.random.default_rng(1)
    for _ in range(5000):
        n = int(rng.integers(0, 300))
        buf = bytes(rng.integers(0, 256, n, dtype=np.uint8))
        if rng.random() < 0.5 and n >= 4:  # a valid header with a random body
            buf = b"VT" + bytes([wire.VERSION, int(rng.integers(0, 16))]) + buf[4:]
        try:
            wire.decode(buf)
        except WireError:
            pass


def test_keys_are_per_vehicle_and_validated():
    a, b = Keys("1"), Keys("2")
    assert a.state != b.state and a.state.startswith("vtol/1/")
    assert a.alive("sim") == "vtol/1/alive/sim"
    with pytest.raises(ValueError):
        Keys("a/b")
    with pytest.raises(ValueError):
        Keys("*")


def test_state_announces_the_next_time_or_nan():
    x = np.zeros(16)
    assert math.isnan(StateMsg.decode(StateMsg(3, 0.006, x).encode()).t_next)  # not announced
    assert StateMsg.decode(StateMsg(3, 0.006, x, True, 0.008).encode()).t_next == 0.008
    for bad in (math.inf, -math.inf):
        with pytest.raises(WireError, match="t_next"):
            StateMsg.decode(StateMsg(3, 0.006, x, True, bad).encode())


def test_clock_records_checked_on_decode():
    """The clock-control records are checked like the others: unknown op, bad speed, non-finite state."""
    good = wire.ClockRequest(wire.ClockOp.PAUSE).encode()
    assert (wire.decode(good).op, wire.decode(good).steps) == (wire.ClockOp.PAUSE, 0)
    assert math.isnan(wire.decode(good).speed)  # NaN: the pacing is left as it is
    bad_op = good[:4] + bytes([99]) + good[5:]
    with pytest.raises(WireError, match="unknown op 99"):
        wire.decode(bad_op)
    for speed in (-1.0, math.inf):
        with pytest.raises(WireError, match="speed"):
            wire.decode(wire.ClockRequest(wire.ClockOp.FREE, 0, speed).encode())
    x = np.zeros(16)
    x[4] = math.nan
    with pytest.raises(WireError, match="non-finite"):
        wire.decode(wire.ClockReply(Result.ACCEPTED, 1, 0.002, True, x).encode())
    for msg in (wire.StatusRequest(), wire.FlushRequest()):
        with pytest.raises(WireError, match="trailing"):
            wire.decode(msg.encode() + b"x")
    assert Keys("7").clock == "vtol/7/clock"
