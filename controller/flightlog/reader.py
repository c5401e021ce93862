"""A ULog file read back: info, parameters and their changes, logged strings, each topic as numpy arrays.

For ``vtol-sitl log`` and the tests; no dependency beyond numpy. Reads any
ULog of file version 1 (PX4's too: nested formats, ``_padding`` fields, a
trailing padding left out of the records, a file cut mid-message, which ends
the reading where the last whole message ended). A record whose message id has
no subscription, or of the wrong size, is skipped and makes ``corrupt`` True.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from controller.flightlog.ulog import FILE_VERSION, MAGIC, MSG, TYPE_CODES

__all__ = ["ULogData", "ULogReadError", "read_ulog"]

_NP = {"int8_t": "i1", "uint8_t": "u1", "int16_t": "<i2", "uint16_t": "<u2", "int32_t": "<i4", "uint32_t": "<u4",
       "int64_t": "<i8", "uint64_t": "<u8", "float": "<f4", "double": "<f8", "bool": "?", "char": "S1"}


class ULogReadError(ValueError):
    """Not a ULog file (one line for the user)."""


@dataclass
class ULogData:
    """What a ULog holds."""

    start_us: int
    info: dict[str, object] = field(default_factory=dict)
    params: dict[str, float] = field(default_factory=dict)  # the initial ones
    changed_params: list[tuple[int, str, float]] = field(default_factory=list)  # (time of the last record, us)
    messages: list[tuple[int, int, str]] = field(default_factory=list)  # (us, MAVLink severity, text)
    data: dict[tuple[str, int], np.ndarray] = field(default_factory=dict)  # (topic, multi id) -> records
    corrupt: bool = False
    last_us: int = 0

    def topic(self, name: str, multi_id: int = 0) -> dict[str, np.ndarray]:
        """Topic ``name``'s fields as arrays, arrays flattened as ``name[i]`` (KeyError: not logged)."""
        rec = self.data[(name, multi_id)]
        out: dict[str, np.ndarray] = {}
        for f in rec.dtype.names:
            if f.startswith("_padding"):
                continue
            col = rec[f]
            if col.ndim == 1:
                out[f] = col
            else:
                for i in range(col.shape[1]):
                    out[f"{f}[{i}]"] = col[:, i]
        return out

    @property
    def topics(self) -> list[str]:
        return sorted({name for name, _ in self.data})


def _parse_format(text: str) -> tuple[str, list[tuple[str, str, int]]]:
    name, _, body = text.partition(":")
    fields = []
    for part in body.split(";"):
        part = part.strip()
        if not part:
            continue
        t, fname = part.split(" ", 1)
        n = 0
        if "[" in t:
            t, n = t[:-1].split("[")
            n = int(n)
        fields.append((t, fname.strip(), n))
    return name, fields


def _dtype(name: str, formats: dict, top: bool = True) -> np.dtype:
    fields = list(formats[name])
    if top:
        while fields and fields[-1][1].startswith("_padding"):
            fields.pop()  # PX4 leaves a trailing padding out of the records
    parts = []
    for t, fname, n in fields:
        base = np.dtype(_NP[t]) if t in _NP else _dtype(t, formats, top=False)
        parts.append((fname, base, (n,)) if n else (fname, base))
    return np.dtype(parts)


def _info_value(data: bytes, key_len: int):
    key = data[1:1 + key_len].decode("ascii", "replace")
    t, _, name = key.partition(" ")
    raw = data[1 + key_len:]
    base = t.split("[")[0]
    if base == "char":
        return name, raw.decode("utf-8", "replace")
    code = TYPE_CODES.get(base)
    if code is None or struct.calcsize("<" + code) > len(raw):
        return name, raw
    return name, struct.unpack_from("<" + code, raw)[0]


def read_ulog(path: str | Path) -> ULogData:
    """Read ``path`` (module docstring). Raises :class:`ULogReadError` when it is not a ULog."""
    blob = Path(path).read_bytes()
    if len(blob) < 16 or blob[:7] != MAGIC:
        raise ULogReadError(f"{path}: not a ULog file (no ULog header)")
    if blob[7] > FILE_VERSION:
        raise ULogReadError(f"{path}: ULog file version {blob[7]}, this reader knows {FILE_VERSION}")
    out = ULogData(start_us=struct.unpack_from("<Q", blob, 8)[0])
    formats: dict[str, list] = {}
    subs: dict[int, tuple[str, int]] = {}
    chunks: dict[int, list[bytes]] = {}
    pos, n = 16, len(blob)
    last = 0
    in_data = False  # past the definitions: a parameter is a change
    while pos + 3 <= n:
        size, kind = struct.unpack_from("<HB", blob, pos)
        if pos + 3 + size > n:
            break  # cut mid-message: the reading ends here
        body = blob[pos + 3:pos + 3 + size]
        pos += 3 + size
        if kind in (MSG["data"], MSG["add_subscription"], MSG["logging"], MSG["logging_tagged"]):
            in_data = True
        if kind == MSG["data"]:
            (mid,) = struct.unpack_from("<H", body, 0)
            if mid in subs:
                chunks[mid].append(body[2:])
                if len(body) >= 10:
                    ts = struct.unpack_from("<Q", body, 2)[0]
                    if ts > last:
                        last = ts
            else:
                out.corrupt = True
        elif kind == MSG["format"]:
            name, fields = _parse_format(body.decode("ascii", "replace"))
            formats[name] = fields
        elif kind == MSG["add_subscription"]:
            multi, mid = struct.unpack_from("<BH", body, 0)
            subs[mid] = (body[3:].decode("ascii", "replace"), multi)
            chunks.setdefault(mid, [])
        elif kind in (MSG["info"], MSG["info_multiple"]):
            off = 1 if kind == MSG["info_multiple"] else 0
            k, v = _info_value(body[off:], body[off])
            if kind == MSG["info"]:
                out.info[k] = v
        elif kind == MSG["parameter"]:
            k, v = _info_value(body, body[0])
            if in_data:
                out.changed_params.append((last, k, float(v)))
            else:
                out.params[k] = float(v)
        elif kind == MSG["logging"]:
            level, ts = struct.unpack_from("<BQ", body, 0)
            out.messages.append((ts, level - ord("0") if level >= ord("0") else level,
                                 body[9:].decode("utf-8", "replace")))
        elif kind in (MSG["flag_bits"], MSG["sync"], MSG["dropout"], MSG["logging_tagged"],
                      MSG["parameter_default"], MSG["remove_subscription"]):
            pass
        else:
            out.corrupt = True
    out.last_us = last
    for mid, parts in chunks.items():
        name, multi = subs[mid]
        if not parts or name not in formats:
            continue
        dt = _dtype(name, formats)
        good = [p[:dt.itemsize] for p in parts if len(p) >= dt.itemsize]
        if len(good) != len(parts):
            out.corrupt = True
        if good:
            out.data[(name, multi)] = np.frombuffer(b"".join(good), dtype=dt)
    return out
