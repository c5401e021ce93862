"""The wire schema: round trips, and every malformed payload rejected with WireError.

Every record is made from its declaration (:mod:`controller.transport.schema`): generated records of
every type round-trip bit for bit, a non-finite value in any float field is refused, each record's
bytes are pinned (a change to them needs a new ``VERSION``), and the hot path's hand-packed payloads
are the records' own bytes.
"""

import dataclasses
import hashlib
import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.model import measurements as M
from controller.transport import schema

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
                           MissionItem(ItemKind.WAYPOINT, 2, (1.0, 2.0, -5.0), 0.0, 1.2, True)), cruise_speed=3.0),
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
    with pytest.raises(WireError, match="trailing"):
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


# ---- every record from its declaration ---------------------------------------------------------------
RECORDS = sorted(wire.RECORDS.values(), key=lambda c: c.TYPE)


BIG = 1e300  # finite values this large still sum without overflowing (a head sums its floats to check them)
FINITE = st.floats(-BIG, BIG)


def _float_strategy(spec, *, finite_only=False):
    s = st.floats(min_value=-BIG if spec.lo is None else spec.lo, max_value=BIG if spec.hi is None else spec.hi)
    if spec.allow != "finite" and not finite_only:
        s = st.one_of(s, st.just(math.nan))
    return s


def _zone():
    vertex = st.tuples(FINITE, FINITE)
    circle = st.tuples(st.booleans(), st.tuples(vertex), st.floats(min_value=1e-3, max_value=1e4))
    polygon = st.tuples(st.booleans(), st.lists(vertex, max_size=6).map(tuple), st.just(0.0))
    return st.one_of(circle, polygon)


def _strategy(spec):
    """Values of ``spec`` that round-trip exactly (the canonical form of each)."""
    if isinstance(spec, schema.Int):
        bits = 8 * struct.calcsize(spec.codes)
        lo, hi = (-(1 << bits - 1), (1 << bits - 1) - 1) if spec.codes.islower() else (0, (1 << bits) - 1)
        return st.integers(lo, hi if spec.hi is None else spec.hi)
    if isinstance(spec, schema.Float):
        return _float_strategy(spec)
    if isinstance(spec, schema.Vector):
        v = st.tuples(*[_float_strategy(spec)] * spec.shape[0])
        return v.map(np.array) if spec.array else v
    if isinstance(spec, schema.Bool):
        return st.booleans()
    if isinstance(spec, schema.Enum):
        return st.sampled_from(list(spec.cls))
    if isinstance(spec, schema.Flags):
        return st.sets(st.sampled_from(list(spec.cls))).map(
            lambda fs: spec.cls(sum(int(f) for f in fs)))
    if isinstance(spec, schema.Text):
        return st.text(max_size=spec.limit // 4)  # fits: four bytes a character at most
    if isinstance(spec, schema.Bytes):
        return st.binary(max_size=min(spec.limit, 64))
    if isinstance(spec, schema.Group):
        return st.tuples(*[_strategy(s) for s in spec.specs])
    if isinstance(spec, schema.Many):
        element = _zone() if isinstance(spec.element, schema.Via) else _strategy(spec.element)
        return st.lists(element, max_size=min(spec.limit, 5)).map(tuple)
    if isinstance(spec, schema._RecordElement):
        return _record(spec.cls)
    raise TypeError(f"no strategy for {spec!r}")


@st.composite
def _sensor_block(draw, t):
    meas = M.empty_measurements()
    n = draw(st.integers(0, M.MAX_IMU))
    times = sorted(draw(st.lists(st.floats(-10.0, t), min_size=n, max_size=n)))
    fin = st.floats(-1e3, 1e3)
    for i, ti in enumerate(times):
        row = M.M_IMU + i * M.IMU_STRIDE
        meas[row] = ti
        meas[row + 1:row + M.IMU_STRIDE] = draw(st.lists(fin, min_size=6, max_size=6))
    g = M.M_GPS
    meas[g + M.G_T] = draw(st.floats(-10.0, t))
    meas[g + 1:g + 7] = draw(st.lists(fin, min_size=6, max_size=6))
    meas[g + 7:g + 11] = draw(st.lists(st.floats(0.0, 1e3), min_size=4, max_size=4))
    meas[g + M.G_FIX] = draw(st.integers(0, 8))
    meas[g + M.G_SATS] = draw(st.integers(0, 255))
    meas[M.M_BARO] = draw(st.floats(-10.0, t))
    meas[M.M_BARO + 1] = draw(st.floats(1.0, 2e5))
    meas[M.M_BARO + 2] = draw(fin)
    meas[M.M_MAG] = draw(st.floats(-10.0, t))
    meas[M.M_MAG + 1:M.M_MAG + 4] = draw(st.lists(fin, min_size=3, max_size=3))
    meas[M.M_N_IMU] = n
    meas[M.M_FLAGS] = draw(st.integers(0, 127))
    return meas


@st.composite
def _record(draw, cls):
    kw = {}
    for spec in schema.codec_of(cls).specs:
        if isinstance(spec, schema.OptionalFloat):
            kw[spec.flag] = present = draw(st.booleans())
            kw[spec.name] = draw(FINITE) if present else spec.absent
        elif spec.name == "meas":
            kw["meas"] = draw(_sensor_block(kw["t"]))
        elif spec.name == "t" and cls is wire.SensedStateMsg:
            kw["t"] = draw(st.floats(0.0, 1e6))
        else:
            kw[spec.name] = draw(_strategy(spec))
    if cls is wire.AttitudeSetpointMsg and any(math.isnan(v) for v in kw["sigma"]) \
            and any(math.isnan(v) for v in kw["rates_body"]):
        kw["rates_body"] = (0.0, 0.0, 0.0)  # one of the two is needed
    if cls is wire.ParamRequest and kw["op"] == ParamOp.SET and not math.isfinite(kw["value"]):
        kw["value"] = 1.0  # a SET's value is finite
    return cls(**kw)


@pytest.mark.parametrize("cls", RECORDS, ids=lambda c: c.__name__)
@settings(derandomize=True, max_examples=25, deadline=None)
@given(data=st.data())
def test_every_record_round_trips_bit_for_bit(cls, data):
    msg = data.draw(_record(cls))
    buf = msg.encode()
    back = wire.decode(buf)
    assert type(back) is cls and back.encode() == buf
    for spec in schema.codec_of(cls).specs:  # each field comes back as its declared kind
        v = getattr(back, spec.name)
        if isinstance(spec, schema.Vector):
            assert isinstance(v, np.ndarray) if spec.array else isinstance(v, tuple)
        elif isinstance(spec, (schema.Enum, schema.Flags)):
            assert isinstance(v, spec.cls)
        elif isinstance(spec, schema.Text):
            assert v == getattr(msg, spec.name)


def _float_fields(allow):
    return [(cls, spec.name) for cls in RECORDS for spec in schema.codec_of(cls).specs
            if isinstance(spec, (schema.Float, schema.Vector)) and spec.allow == allow]


@pytest.mark.parametrize("cls,name", _float_fields("finite"), ids=lambda v: getattr(v, "__name__", v))
@settings(derandomize=True, max_examples=10, deadline=None)
@given(data=st.data(), bad=st.sampled_from([math.nan, math.inf, -math.inf]))
def test_a_non_finite_value_in_any_float_field_is_refused(cls, name, data, bad):
    msg = data.draw(_record(cls))
    old = getattr(msg, name)
    if isinstance(old, float):
        new = bad
    else:
        new = list(old)
        new[data.draw(st.integers(0, len(new) - 1))] = bad
        new = np.array(new) if isinstance(old, np.ndarray) else tuple(new)
    with pytest.raises(WireError, match="non-finite"):
        wire.decode(dataclasses.replace(msg, **{name: new}).encode())


@pytest.mark.parametrize("cls,name", _float_fields("nan"), ids=lambda v: getattr(v, "__name__", v))
def test_nan_means_not_given_but_an_infinity_is_refused(cls, name):
    msg = _canonical_record(cls)
    old = getattr(msg, name)
    for bad in (math.inf, -math.inf):
        new = bad if isinstance(old, float) else type(old)((bad,) + tuple(old)[1:])
        with pytest.raises(WireError, match="infinite"):
            wire.decode(dataclasses.replace(msg, **{name: new}).encode())
    assert wire.decode(msg.encode()).encode() == msg.encode()


def test_nested_non_finite_values_are_refused():
    for bad in (math.nan, math.inf):
        for msg in (MissionRequest(1, (MissionItem(ItemKind.WAYPOINT, 1, (0.0, 0.0, -3.0), param2=bad),)),
                    wire.RallyRequest(((1.0, bad, -5.0),)),
                    wire.FenceRequest(((True, ((0.0, 0.0), (bad, 1.0), (1.0, 0.0)), 0.0),)),
                    wire.FenceRequest(((False, ((0.0, 0.0),), bad),))):
            with pytest.raises(WireError, match="non-finite"):
                wire.decode(msg.encode())
    with pytest.raises(WireError, match="yaw is infinite"):
        wire.decode(MissionRequest(1, (MissionItem(ItemKind.WAYPOINT, 1, yaw=math.inf, has_yaw=True),)).encode())


def _canonical(spec, i: int):
    """A fixed value of ``spec`` (the ``i``-th field), for the pinned bytes."""
    if isinstance(spec, schema.Int):
        return 7 + i
    if isinstance(spec, schema.Float):
        return 0.5 if spec.hi is not None and spec.hi <= 1.0 else (spec.lo or 0.0) + 1.25 + i
    if isinstance(spec, schema.Vector):
        v = tuple(0.5 if spec.hi is not None else 0.25 * (k + i) for k in range(spec.shape[0]))
        return np.array(v) if spec.array else v
    if isinstance(spec, schema.Bool):
        return True
    if isinstance(spec, schema.Enum):  # the first member and the first flag: pins that hold as enums grow
        return list(spec.cls)[0]
    if isinstance(spec, schema.Flags):
        return list(spec.cls)[0]
    if isinstance(spec, schema.Text):
        return f"text {i}: déjà vu"
    if isinstance(spec, schema.Bytes):
        return bytes(range(i, i + 40))
    if isinstance(spec, schema.Group):
        return tuple(_canonical(s, i + k) for k, s in enumerate(spec.specs))
    if isinstance(spec, schema.Many):
        if isinstance(spec.element, schema.Via):
            return ((True, ((1.0, 2.0), (3.0, -4.0), (5.0, 6.0)), 0.0), (False, ((7.0, 8.0),), 9.5))
        return tuple(_canonical(spec.element, i + k) for k in range(2))
    if isinstance(spec, schema._RecordElement):
        return _canonical_record(spec.cls)
    raise TypeError(spec)


def _canonical_record(cls):
    kw = {}
    for i, spec in enumerate(schema.codec_of(cls).specs):
        if isinstance(spec, schema.OptionalFloat):
            kw[spec.name], kw[spec.flag] = 0.75, True
        elif spec.name == "meas":
            kw["meas"] = M.empty_measurements()
        else:
            kw[spec.name] = _canonical(spec, i)
    return cls(**kw)


#: sha256 (first 16 hex digits) of each record's canonical payload, checked against the encoder before the
#: records were declared field by field: the same bytes. A change here changes the wire: bump VERSION with it.
#: (The canonical value of an enum is its first member, of a flag word its first flag, so a member added at
#: the end moves no pin.)
PINNED = {
    "StateMsg": "d5b37d945a02150c", "CommandMsg": "0c51c41bf792d63d", "StatusMsg": "7f40851bbef551f9",
    "SimStatusMsg": "6032b3b0def7ab3b", "EventMsg": "1ffc399fd1a067ea", "CommandRequest": "43bc1441fe92be4c",
    "MissionRequest": "d0fba8a5f49a0353", "ParamRequest": "592958ca58d229d0", "ParamReply": "04b69fc839a392e8",
    "Reply": "bb16d59229866631", "ManualControlMsg": "0513eb7fafaf8842", "RallyRequest": "4959c0e7a6cf8f91",
    "OffboardSetpointMsg": "b86819d876b25a44", "AttitudeSetpointMsg": "66bda5e8336093bf", "BatteryMsg": "08f5c5d4e1b0fbf9",
    "GroundLinkMsg": "a7b0d9df44e818fd", "FenceRequest": "9af5c1127737c3c0", "ClockRequest": "7f08dfb496e34a6a",
    "ClockReply": "b41819a9a2a62bb1", "StatusRequest": "dee8540f7a2a21fb", "FlushRequest": "903022c8a07bb31c",
    "SensedStateMsg": "f8983f5c7afec20d", "EstimatorStatusMsg": "beca54f0093fd378",
    "FailureRequest": "bdaa21d9ff6c716f",
    # the flight logs' records, pinned when they were added
    "LogListRequest": "238e185afb3403f5", "LogListReply": "5147951a5651d4f1", "LogDataRequest": "7c4ee8b43ab53dec",
    "LogDataReply": "e25bb6d1cac27584", "LogEraseRequest": "ca67855bef427b47",
    "FlightCheckRequest": "d277b7b301b1911e", "FlightCheckReply": "adcfbddb4ab0b9e1",
    "FollowTargetMsg": "8108db81b2a4adf6",
}


@pytest.mark.parametrize("cls", RECORDS, ids=lambda c: c.__name__)
def test_the_bytes_are_pinned(cls):
    assert hashlib.sha256(_canonical_record(cls).encode()).hexdigest()[:16] == PINNED[cls.__name__]


def test_the_hot_path_packs_the_records_own_bytes():
    x = np.linspace(-3.0, 4.0, 16)
    assert wire.encode_state(9, 0.018, x, True, 0.02) == StateMsg(9, 0.018, x, True, 0.02).encode()
    assert wire.STATE_BODY is StateMsg.BODY and wire.COMMAND_BODY is CommandMsg.BODY
    meas = _canonical_record(wire.SensedStateMsg).meas
    meas[M.M_N_IMU], meas[M.M_IMU], meas[M.M_BARO + 1] = 1, 0.01, 101325.0
    sensed = wire.SensedStateMsg(9, 0.018, x, True, 0.02, meas)
    buf = wire.encode_sensed_state(9, 0.018, x, True, 0.02, meas)
    assert buf == sensed.encode()
    into = M.empty_measurements()
    assert wire.decode_sensed_into(buf, into) == wire.STATE_BODY.unpack_from(buf, 4)
    assert np.array_equal(into, wire.SensedStateMsg.decode(buf).meas)


def _specs_within(spec):
    yield spec
    inner = getattr(spec, "element", None)
    if isinstance(inner, schema._RecordElement):
        for s in schema.codec_of(inner.cls).specs:
            yield from _specs_within(s)
    elif isinstance(inner, schema.Via):
        for s in inner.codec.specs:
            yield from _specs_within(s)
    elif inner is not None:
        yield from _specs_within(inner)
    for s in getattr(spec, "specs", ()):
        yield from _specs_within(s)


def test_every_float_field_states_its_unit():
    for cls in RECORDS:
        for spec in (s for top in schema.codec_of(cls).specs for s in _specs_within(top)):
            if isinstance(spec, (schema.Float, schema.Vector, schema.OptionalFloat)):
                assert spec.unit, f"{cls.__name__}: a float field without a unit ({spec.name or spec.describe()})"


def test_text_longer_than_its_field_is_cut_on_a_character():
    msg = EventMsg(Severity.INFO, "link", "é" * 150)  # 300 bytes of UTF-8 for 200
    back = wire.decode(msg.encode())
    assert back.text == "é" * 100
    msg = EventMsg(Severity.INFO, "link", "a" + "€" * 80)  # 241 bytes: a three-byte character at the cut
    assert wire.decode(msg.encode()).text == "a" + "€" * 66
