"""The flight-log records of the wire schema (controller.transport.wire): round trips and bad payloads refused."""

from __future__ import annotations

import struct

import pytest

from controller.model.enums import Result
from controller.transport import wire

MESSAGES = [
    wire.LogListRequest(),
    wire.LogListReply(Result.ACCEPTED, (("2025-01-01/12_00_00.ulg", 1735732800, 408204), ("flight.ulg", 1735732800, 9)),
                      ""),
    wire.LogListReply(Result.ACCEPTED, ()),
    wire.LogDataRequest("2025-01-01/12_00_00.ulg", 46080, 32768),
    wire.LogDataReply(Result.ACCEPTED, 46080, bytes(range(256)) * 100),
    wire.LogDataReply(Result.UNKNOWN, 0, b"", "no log 'x.ulg'"),
    wire.LogEraseRequest(),
]


@pytest.mark.parametrize("msg", MESSAGES, ids=lambda m: type(m).__name__)
def test_round_trip(msg):
    buf = msg.encode()
    back = wire.decode(buf)
    assert back == msg and back.encode() == buf


@pytest.mark.parametrize("msg", MESSAGES, ids=lambda m: type(m).__name__)
def test_truncated_or_padded_payload_refused(msg):
    buf = msg.encode()
    for bad in ([buf[:cut] for cut in (0, 3, len(buf) - 1)] if len(buf) > 4 else [buf[:3]]) + [buf + b"\0"]:
        with pytest.raises(wire.WireError):
            type(msg).decode(bad)


def test_a_request_for_more_than_a_chunk_is_refused():
    buf = wire.LogDataRequest("x", 0, wire.MAX_LOG_CHUNK + 1).encode()
    with pytest.raises(wire.WireError, match="more than"):
        wire.decode(buf)
    with pytest.raises(wire.WireError):
        wire.LogDataReply(Result.ACCEPTED, 0, bytes(wire.MAX_LOG_CHUNK + 1)).encode()


def test_a_listing_over_its_limit_and_an_unknown_result_are_refused():
    full = wire.LogListReply(Result.ACCEPTED, tuple((f"{i}.ulg", i, i) for i in range(wire.MAX_LOG_ENTRIES)))
    assert len(wire.decode(full.encode()).entries) == wire.MAX_LOG_ENTRIES
    with pytest.raises(wire.WireError):
        wire.LogListReply(Result.ACCEPTED, full.entries + (("x.ulg", 0, 0),)).encode()
    buf = bytearray(wire.LogListReply(Result.ACCEPTED, ()).encode())
    buf[4] = 99
    with pytest.raises(wire.WireError, match="unknown result"):
        wire.decode(bytes(buf))
    assert struct.unpack_from("<H", wire.LogListReply(Result.ACCEPTED, ()).encode(), 5) == (0,)
