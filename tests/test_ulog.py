"""controller.flightlog.ulog: layouts, messages and files as PX4's ULog spec has them, read back by pyulog."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import pyulog
from controller.flightlog import ulog
from controller.flightlog.reader import ULogReadError, read_ulog
from controller.flightlog.ulog import Field, Format


def _file(path, fmt: Format, rows: list[tuple], *, strings=(), params=(("MAV_TYPE", 2, True),), changes=()):
    """A whole file: definitions, one subscription, the rows, strings and parameter changes after them."""
    s = ulog.data_struct(fmt)
    parts = [ulog.header(1000), ulog.flag_bits(), ulog.format_message(fmt), ulog.info_message("sys_name", "PX4"),
             ulog.info_message("ver_sw_release", 0x010F04FF, "uint32_t")]
    parts += [ulog.param_message(n, v, i) for n, v, i in params]
    parts.append(ulog.subscription_message(0, 0, fmt.name))
    for row in rows:
        b = bytearray(s.size)
        s.pack_into(b, 0, s.size - 3, ord("D"), 0, *row)
        parts.append(bytes(b))
    parts += [ulog.logging_message(sev, t, text) for sev, t, text in strings]
    parts += [ulog.param_message(n, v, i) for n, v, i in changes]
    f = ulog.ULogFile(path, b"".join(parts), 1000, 0)
    f.close()
    return path


def test_a_format_is_its_text_and_its_struct():
    fmt = Format("vehicle_thrust_setpoint", (Field("uint64_t", "timestamp"), Field("uint64_t", "timestamp_sample"),
                                             Field("float", "xyz", 3)))
    assert fmt.text == "vehicle_thrust_setpoint:uint64_t timestamp;uint64_t timestamp_sample;float[3] xyz;"
    assert fmt.size == 28 and ulog.data_struct(fmt).size == 3 + 2 + 28  # packed, no padding


@pytest.mark.parametrize("fields, why", [
    ((Field("float", "x"),), "first field"),
    ((Field("uint64_t", "timestamp"), Field("float", "x"), Field("double", "x")), "twice"),
])
def test_a_bad_format_is_refused(fields, why):
    with pytest.raises(ValueError, match=why):
        Format("t", fields)


@pytest.mark.parametrize("args", [("float32", "x"), ("float", "a b"), ("char", "s"), ("float", "x", -1)])
def test_a_bad_field_is_refused(args):
    with pytest.raises(ValueError):
        Field(*args)


def test_the_header_and_flag_bits_are_as_the_spec_says():
    h = ulog.header(123456789)
    assert h[:7] == b"\x55\x4c\x6f\x67\x01\x12\x35" and h[7] == 1 and struct.unpack("<Q", h[8:])[0] == 123456789
    b = ulog.flag_bits()
    assert struct.unpack("<HB", b[:3]) == (40, ord("B")) and b[3:] == bytes(40)


def test_strings_and_parameters_read_back_with_their_types_and_levels(tmp_path):
    fmt = Format("t", (Field("uint64_t", "timestamp"), Field("float", "x")))
    p = _file(tmp_path / "a.ulg", fmt, [(1000, 1.5), (2000, 2.5)], strings=[(4, 2000, "geofence breached"), (6, 2000, "mode HOLD")],
              params=[("MAV_TYPE", 2, True), ("MPC_THR_HOVER", 0.5, False)], changes=[("MPC_THR_HOVER", 0.4, False)])
    u = pyulog.ULog(str(p))
    assert not u.file_corruption
    assert u.initial_parameters == {"MAV_TYPE": 2, "MPC_THR_HOVER": 0.5}
    assert isinstance(u.initial_parameters["MAV_TYPE"], int)
    assert [(t, n, pytest.approx(v)) for t, n, v in u.changed_parameters] == [(2000, "MPC_THR_HOVER", 0.4)]
    assert [(m.log_level_str(), m.timestamp, m.message) for m in u.logged_messages] == [
        ("WARNING", 2000, "geofence breached"), ("INFO", 2000, "mode HOLD")]
    ours = read_ulog(p)
    assert ours.messages == [(2000, 4, "geofence breached"), (2000, 6, "mode HOLD")]
    assert ours.params == {"MAV_TYPE": 2.0, "MPC_THR_HOVER": 0.5} and ours.changed_params[0][1] == "MPC_THR_HOVER"
    assert ours.info["ver_sw_release"] == 0x010F04FF and ours.info["sys_name"] == "PX4"


_TYPES = ["int8_t", "uint8_t", "int16_t", "uint16_t", "int32_t", "uint32_t", "int64_t", "uint64_t", "float",
          "double", "bool"]
_LIMITS = {"int8_t": 2**7, "uint8_t": 2**8, "int16_t": 2**15, "uint16_t": 2**16, "int32_t": 2**31,
           "uint32_t": 2**32, "int64_t": 2**63, "uint64_t": 2**64}


def _value(draw, t):
    if t in ("float", "double"):
        return draw(st.floats(allow_nan=False, width=32 if t == "float" else 64))
    if t == "bool":
        return draw(st.booleans())
    lim = _LIMITS[t]
    lo = -lim if t.startswith("int") else 0
    return draw(st.integers(lo, lim - 1 if not t.startswith("int") else lim - 1))


@st.composite
def _layouts(draw):
    n = draw(st.integers(1, 6))
    fields = [Field("uint64_t", "timestamp")]
    for i in range(n):
        t = draw(st.sampled_from(_TYPES))
        fields.append(Field(t, f"f{i}", draw(st.sampled_from([0, 0, 2, 3]))))
    fmt = Format("gen", tuple(fields))
    rows = []
    for k in range(draw(st.integers(1, 5))):
        row = [1000 * (k + 1)]
        for f in fields[1:]:
            row += [_value(draw, f.type) for _ in range(max(f.count, 1))]
        rows.append(tuple(row))
    return fmt, rows


@settings(derandomize=True, max_examples=40, deadline=None)
@given(_layouts())
def test_any_layout_reads_back_the_same_in_pyulog_and_here(tmp_path_factory, layout):
    fmt, rows = layout
    p = _file(tmp_path_factory.mktemp("gen") / "g.ulg", fmt, rows)
    u = pyulog.ULog(str(p))
    assert not u.file_corruption
    d = u.get_dataset("gen").data
    ours = read_ulog(p).topic("gen")
    k = 1
    for f in fmt.fields[1:]:
        names = [f.name] if not f.count else [f"{f.name}[{i}]" for i in range(f.count)]
        for name in names:
            want = np.array([r[k] for r in rows])
            for got in (d[name], ours[name]):
                if f.type == "float":
                    assert np.array_equal(got, want.astype(np.float32))
                else:
                    assert np.array_equal(got.astype(want.dtype if f.type != "bool" else bool), want)
            k += 1
    assert list(ours["timestamp"]) == [r[0] for r in rows]


def test_a_file_cut_anywhere_reads_up_to_its_last_whole_message(tmp_path):
    fmt = Format("t", (Field("uint64_t", "timestamp"), Field("float", "x", 3)))
    whole = _file(tmp_path / "w.ulg", fmt, [(1000 * k, 1.0, 2.0, float(k)) for k in range(1, 30)]).read_bytes()
    record = 3 + 2 + fmt.size
    data_start = len(whole) - 29 * record
    for cut in range(data_start, len(whole) + 1, 7):
        p = tmp_path / "cut.ulg"
        p.write_bytes(whole[:cut])
        u = pyulog.ULog(str(p))
        n = (cut - data_start) // record
        assert not u.file_corruption
        got = u.get_dataset("t").data["timestamp"] if n else []
        assert list(got) == [1000 * k for k in range(1, n + 1)]
        assert len(read_ulog(p).data.get(("t", 0), [])) == n


def test_not_a_ulog_is_one_error(tmp_path):
    p = tmp_path / "x.ulg"
    p.write_bytes(b"not a log at all")
    with pytest.raises(ULogReadError, match="not a ULog"):
        read_ulog(p)
