"""ULog, PX4's flight log format (file version 1): layouts declared once, the messages as bytes, a file.

As PX4's dev guide "ULog File Format" defines it, little-endian throughout:

- a 16-byte header: the magic ``ULog`` ``01 12 35``, the file version (1) and
  the start time (uint64, us);
- messages, each ``uint16 size`` (of the payload), ``uint8 type``, payload.
  The *definitions* come first: ``B`` flag bits (first of all), ``F`` formats,
  ``I`` info, ``P`` parameters. The *data* section starts at the first ``A``
  (a subscription: multi id, message id, format name) or ``L``: ``D`` data
  (message id and the packed fields), ``L`` logged strings (level ``'0'`` ..
  ``'7'``, time, text), ``P`` (a parameter change), ``S`` sync.

A :class:`Format` is declared once as its :class:`Field` s (ULog type, name,
array length) and gives both its ``F`` text and the :class:`struct.Struct`
that packs a ``D`` message of it (header included: one ``pack_into`` per
record, measured the cheapest way to pack, ``benchmarks/bench_ulog.py``).
Fields are packed without padding, as a reader lays them out from the text.

:class:`ULogFile` is one file being written: its definitions at once, then
whatever bytes it is given, appended with ``os.write`` (straight to the
operating system, so a process killed with SIGKILL leaves every byte it
wrote; readers accept a file cut mid-message).
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from pathlib import Path

__all__ = ["MAGIC", "FILE_VERSION", "SYNC_MAGIC", "TYPE_CODES", "MSG", "Field", "Format", "header", "flag_bits",
           "format_message", "info_message", "param_message", "subscription_message", "logging_message",
           "sync_message", "data_struct", "log_level", "ULogFile", "MAX_PAYLOAD"]

MAGIC = b"ULog\x01\x12\x35"
FILE_VERSION = 1
SYNC_MAGIC = bytes((0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12))
MAX_PAYLOAD = 0xFFFF  # a message's size is a uint16

#: ULog's types and their struct codes.
TYPE_CODES = {"int8_t": "b", "uint8_t": "B", "int16_t": "h", "uint16_t": "H", "int32_t": "i", "uint32_t": "I",
              "int64_t": "q", "uint64_t": "Q", "float": "f", "double": "d", "bool": "?", "char": "c"}

#: Message types (the byte after the size).
MSG = {name: ord(c) for name, c in (("flag_bits", "B"), ("format", "F"), ("info", "I"), ("info_multiple", "M"),
                                     ("parameter", "P"), ("parameter_default", "Q"), ("add_subscription", "A"),
                                     ("remove_subscription", "R"), ("data", "D"), ("logging", "L"),
                                     ("logging_tagged", "C"), ("sync", "S"), ("dropout", "O"))}

_HEAD = struct.Struct("<HB")


@dataclass(frozen=True)
class Field:
    """One field of a format: its ULog type, its name and, for an array, its length (0: a scalar)."""

    type: str
    name: str
    count: int = 0

    def __post_init__(self) -> None:
        if self.type not in TYPE_CODES:
            raise ValueError(f"field {self.name!r}: {self.type!r} is not a ULog type")
        if self.count < 0 or (self.type == "char" and self.count == 0):
            raise ValueError(f"field {self.name!r}: bad array length {self.count}")
        if not self.name or any(c in self.name for c in " ;:[]"):
            raise ValueError(f"field name {self.name!r}")

    @property
    def text(self) -> str:
        """``type name`` or ``type[n] name``, as a format message writes it."""
        return f"{self.type}[{self.count}] {self.name}" if self.count else f"{self.type} {self.name}"

    @property
    def code(self) -> str:
        """Its struct code: a char array is one ``bytes`` value, any other array ``count`` values."""
        if self.type == "char":
            return f"{self.count}s"
        return TYPE_CODES[self.type] * max(self.count, 1)


@dataclass(frozen=True)
class Format:
    """A message layout: its name and fields (a topic's starts with ``uint64_t timestamp``, us)."""

    name: str
    fields: tuple[Field, ...]

    def __post_init__(self) -> None:
        names = [f.name for f in self.fields]
        if len(set(names)) != len(names):
            raise ValueError(f"format {self.name!r}: a field name twice")
        if not self.fields or self.fields[0] != Field("uint64_t", "timestamp"):
            raise ValueError(f"format {self.name!r}: the first field must be 'uint64_t timestamp'")

    @property
    def text(self) -> str:
        """The ``F`` message's text: ``name:type field;type field;...``."""
        return self.name + ":" + "".join(f.text + ";" for f in self.fields)

    @property
    def code(self) -> str:
        return "".join(f.code for f in self.fields)

    @property
    def size(self) -> int:
        """Bytes of one record of it."""
        return struct.calcsize("<" + self.code)


def data_struct(fmt: Format) -> struct.Struct:
    """The struct of a whole ``D`` message of ``fmt``: ``pack_into(buf, pos, size, ord('D'), msg_id, *values)``."""
    return struct.Struct("<HBH" + fmt.code)


# --------------------------------------------------------------------------- messages as bytes
def _message(kind: str, payload: bytes) -> bytes:
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"ULog {kind} message of {len(payload)} bytes (at most {MAX_PAYLOAD})")
    return _HEAD.pack(len(payload), MSG[kind]) + payload


def header(start_us: int) -> bytes:
    """The file header: magic, version, start time (us)."""
    return MAGIC + bytes((FILE_VERSION,)) + struct.pack("<Q", int(start_us))


def flag_bits(compat: int = 0, incompat: int = 0) -> bytes:
    """The ``B`` message: compat and incompat flags (the first byte of each; none set by this writer), no
    appended data."""
    return _message("flag_bits", bytes((compat & 0xFF,)) + bytes(7) + bytes((incompat & 0xFF,)) + bytes(7)
                    + bytes(24))


def format_message(fmt: Format) -> bytes:
    return _message("format", fmt.text.encode("ascii"))


def _value(type_: str, value) -> tuple[str, bytes]:
    """(the key's type text, the value's bytes) of an info or parameter value."""
    if type_ == "char":
        b = str(value).encode("utf-8")[:MAX_PAYLOAD - 300]
        return f"char[{len(b)}]", b
    return type_, struct.pack("<" + TYPE_CODES[type_], value)


def info_message(key: str, value, type_: str = "char") -> bytes:
    """An ``I`` message: ``key`` of ULog type ``type_`` (``"char"``: a string of any length)."""
    t, b = _value(type_, value)
    k = f"{t} {key}".encode("ascii")
    return _message("info", bytes((len(k),)) + k + b)


def param_message(name: str, value: float, integer: bool) -> bytes:
    """A ``P`` message: ``int32_t`` for a whole-number parameter, else ``float`` (PX4's two parameter types)."""
    t, b = _value("int32_t", int(round(value))) if integer else _value("float", float(value))
    k = f"{t} {name}".encode("ascii")
    return _message("parameter", bytes((len(k),)) + k + b)


def subscription_message(msg_id: int, multi_id: int, name: str) -> bytes:
    """An ``A`` message: records of format ``name`` (instance ``multi_id``) come with id ``msg_id``."""
    return _message("add_subscription", struct.pack("<BH", multi_id, msg_id) + name.encode("ascii"))


def log_level(severity: int) -> int:
    """The ``L`` message's level byte of a MAVLink severity (0 emergency .. 7 debug): ``'0'`` .. ``'7'``
    (PX4's logger writes the ASCII digit)."""
    return ord("0") + min(max(int(severity), 0), 7)


def logging_message(severity: int, t_us: int, text: str) -> bytes:
    """An ``L`` message: a logged string at ``t_us``."""
    b = text.encode("utf-8", "replace")[:MAX_PAYLOAD - 9]
    return _message("logging", struct.pack("<BQ", log_level(severity), int(t_us)) + b)


def sync_message() -> bytes:
    return _message("sync", SYNC_MAGIC)


# --------------------------------------------------------------------------- a file
class ULogFile:
    """One ``.ulg`` file being written (module docstring).

    Parameters
    ----------
    path : path
        Created (its folder too) or replaced.
    definitions : bytes
        Everything before the data: header, flag bits, formats, info,
        parameters, subscriptions. Written at once.
    start_us : int
        The header's start time (us), kept for the listing.
    utc_start_s : int
        The UTC time (s) the log starts at, kept for the listing.
    """

    def __init__(self, path: str | os.PathLike, definitions: bytes, start_us: int, utc_start_s: int) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.start_us = int(start_us)
        self.utc_start_s = int(utc_start_s)
        self._fd: int | None = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self.size = 0
        self.write(definitions)

    @property
    def closed(self) -> bool:
        return self._fd is None

    def write(self, data) -> None:
        """Append ``data`` (bytes or a memoryview) with ``os.write``: in the operating system's hands on return."""
        if self._fd is None:
            return
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
            self.size += n

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
