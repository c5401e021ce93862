"""Wire records declared once: each field's annotation says what its bytes are.

A record is a frozen dataclass whose fields are annotated
``Annotated[python type, spec]``: the spec (:class:`Int`, :class:`Float`,
:class:`Vector`, :class:`Bool`, :class:`Enum`, :class:`Flags`,
:class:`Text`, :class:`Many`, :class:`OptionalFloat`, or one a record
module writes for a shape of its own) gives the field's wire type, shape and
unit, and checks it on the way in. :class:`Codec` reads the declaration once
and makes from it the struct format, the encoder and the decoder, so a
record's layout is stated nowhere else:

- the bytes are a *head* then a *tail*;
- the head is one little-endian ``struct``: in declaration order, every
  fixed-size field and the element count of every :class:`Many`;
- the tail holds, in declaration order, every :class:`Text` (a ``u16``
  length and that many bytes of UTF-8) and every :class:`Many`'s elements.
  An element is a record (laid out by the same rule), a fixed-size spec, or a
  :class:`Group`: a plain tuple written element by element.

Decoding checks the length, every float (finite unless the spec allows NaN or
anything), every enum and flag word, each spec's bounds, then the record's
own ``check_wire(kw, what)`` classmethod if it has one (checks across fields)
and raises :class:`WireError` for anything else; encoding calls the record's
``check_encode()`` if it has one. The codec's functions are generated Python
(one ``struct`` call for the head, the checks inline), so a declared record
costs what a hand-written one did. The message header (magic, version, type)
is not this module's: :mod:`controller.transport.wire` frames the records
with it (:meth:`Codec.frame`).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
import struct
import typing
from typing import Annotated, Any

import numpy as np

__all__ = [
    "WireError", "Spec", "Int", "U8", "U16", "U32", "I32", "U64", "Float", "Vector", "Bool", "Enum", "Flags",
    "Text", "Many", "Group", "Via", "OptionalFloat", "Codec", "codec_of", "layout", "all_finite", "Annotated",
]

_U16 = struct.Struct("<H")


class WireError(ValueError):
    """A payload that is not a valid message of this schema."""


def all_finite(values) -> bool:
    """Whether every value is finite and their sum is too: one C-level ``fsum`` pass.

    A NaN or an infinity makes the sum non-finite; values so large that their
    sum leaves the double range (an overflow in ``fsum``) are refused as well,
    as the lockstep's own checks refuse them.
    """
    try:
        return math.isfinite(math.fsum(values))
    except (OverflowError, ValueError):  # fsum raises on inf - inf and on an overflow near 1e308
        return False


class Spec:
    """What one field (or one element of a :class:`Many`) is on the wire.

    A spec with ``codes`` has a part of the head (``pack`` gives its values,
    ``unpack`` checks and converts them back); one with ``tail`` writes after
    the head (``write_tail`` / ``read_tail``). ``name`` is the field's, set
    when a :class:`Codec` binds the spec.
    """

    codes = ""  # struct format codes of its part of the head
    tail = False
    unit = ""
    shape: tuple[int, ...] = ()
    name = ""

    def bind(self, name: str, annotation: Any) -> "Spec":
        """A copy of this spec for field ``name`` annotated ``annotation`` (the python type)."""
        s = copy.copy(self)
        s.name = name
        return s

    @property
    def n(self) -> int:
        """How many struct values its part of the head has."""
        return sum(int(k or 1) for k, c in re.findall(r"(\d*)([a-zA-Z?])", self.codes) if c not in "xs")

    def covers(self) -> tuple[str, ...]:
        """The fields whose values this spec carries (its own; more for a spec standing for two)."""
        return (self.name,)

    # the head part
    def pack(self, value) -> tuple:
        raise NotImplementedError

    def unpack(self, vals: tuple, what: str):
        raise NotImplementedError

    # the tail part
    def write_tail(self, value, parts: list) -> None:
        raise NotImplementedError

    def read_tail(self, buf, off: int, kw: dict, what: str) -> tuple[Any, int]:
        """Its value from the tail at ``off`` and the offset after it (``kw``: the fields read so far)."""
        raise NotImplementedError

    # as an element of a Many or a Group: written where it stands
    def encode_value(self, value, parts: list) -> None:
        parts.append(struct.pack("<" + self.codes, *self.pack(value)))

    def decode_value(self, buf, off: int, what: str) -> tuple[Any, int]:
        size = struct.calcsize("<" + self.codes)
        if off + size > len(buf):
            raise WireError(f"{what}: truncated")
        vals = struct.unpack_from("<" + self.codes, buf, off)
        if getattr(self, "allow", None) == "finite" and not all_finite(vals):
            raise WireError(f"{what}: non-finite or out-of-range value")
        return self.unpack(vals, what), off + size

    def describe(self) -> str:
        """The wire type in a few words (for :func:`layout`)."""
        return self.codes

    # code generation (Codec): ``me`` is this spec's name in the generated functions' namespace
    def enc_code(self, src: str, me: str) -> str:
        """Python for its head values in the head's ``pack`` call; ``src`` reads the field (``o.name``)."""
        return f"*{me}.pack({src})"

    def dec_code(self, i: int, j: int, me: str) -> list[tuple[str, str]]:
        """``(keyword, expression)`` pairs making its field(s) from the head values ``v[i:j]``
        (finiteness is checked before, over the whole head)."""
        return [(self.name, f"{me}.unpack(v[{i}:{j}], what)")]


class Int(Spec):
    """An integer: ``code`` one of ``B H I Q`` (unsigned 8 .. 64 bit) or ``b h i q`` (signed).

    ``wrap``: encode the value modulo the width (a counter, a bit word) instead of refusing it;
    ``hi``: the largest value decoding accepts.
    """

    def __init__(self, code: str, unit: str = "1", *, wrap: bool = False, hi: int | None = None) -> None:
        if code not in "BHIQbhiq" or len(code) != 1:
            raise ValueError(f"integer code {code!r}")
        self.codes, self.unit, self.hi = code, unit, hi
        self.mask = (1 << (8 * struct.calcsize(code))) - 1 if wrap else None

    def pack(self, value) -> tuple:
        return (int(value) & self.mask,) if self.mask is not None else (int(value),)

    def unpack(self, vals: tuple, what: str):
        v = vals[0]
        if self.hi is not None and v > self.hi:
            raise WireError(f"{what}: {self.name} {v} is more than {self.hi}")
        return v

    def enc_code(self, src: str, me: str) -> str:
        return f"(int({src}) & {self.mask})" if self.mask is not None else f"int({src})"

    def dec_code(self, i: int, j: int, me: str) -> list[tuple[str, str]]:
        return [(self.name, f"v[{i}]")] if self.hi is None else super().dec_code(i, j, me)

    def describe(self) -> str:
        signed = self.codes.islower()
        return f"{'i' if signed else 'u'}{8 * struct.calcsize(self.codes)}"


def U8(unit: str = "1", **kw) -> Int:
    return Int("B", unit, **kw)


def U16(unit: str = "1", **kw) -> Int:
    return Int("H", unit, **kw)


def U32(unit: str = "1", **kw) -> Int:
    return Int("I", unit, **kw)


def I32(unit: str = "1", **kw) -> Int:
    return Int("i", unit, **kw)


def U64(unit: str = "1", **kw) -> Int:
    return Int("Q", unit, **kw)


_ALLOW = ("finite", "nan", "any")


def _bounds_check(spec, vals, what: str) -> None:
    lo, hi = spec.lo, spec.hi
    for v in vals:
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise WireError(f"{what}: {spec.name} {v!r} outside [{'-inf' if lo is None else lo}, "
                            f"{'inf' if hi is None else hi}]")


def _value_check(spec, vals: tuple, what: str) -> None:
    """``vals`` as ``spec.allow`` and its bounds want them; finiteness (``"finite"``) is the caller's to check,
    over the whole head at once. NaN passes the bounds where NaN is allowed."""
    if spec.allow == "nan":
        for v in vals:
            if math.isinf(v):
                raise WireError(f"{what}: {spec.name or 'a value'} is infinite")
    if spec.lo is not None or spec.hi is not None:
        _bounds_check(spec, [v for v in vals if not math.isnan(v)] if spec.allow == "nan" else vals, what)


class Float(Spec):
    """A float64 in ``unit``.

    ``allow``: ``"finite"`` (default: see :func:`all_finite`, checked over the record's head at once),
    ``"nan"`` (NaN stands for "not given", infinities refused) or ``"any"`` (the record checks it, e.g.
    only for some operation); ``lo`` / ``hi``: inclusive bounds.
    """

    codes = "d"

    def __init__(self, unit: str, *, allow: str = "finite", lo: float | None = None,
                 hi: float | None = None) -> None:
        if allow not in _ALLOW:
            raise ValueError(f"allow {allow!r}, one of {_ALLOW}")
        self.unit, self.allow, self.lo, self.hi = unit, allow, lo, hi

    def pack(self, value) -> tuple:
        return (value,)

    def unpack(self, vals: tuple, what: str):
        _value_check(self, vals, what)
        return vals[0]

    def enc_code(self, src: str, me: str) -> str:
        return src

    def dec_code(self, i: int, j: int, me: str) -> list[tuple[str, str]]:
        if self.lo is not None or self.hi is not None:
            return [(self.name, f"{me}.unpack(v[{i}:{j}], what)")]
        if self.allow == "nan":  # NaN or finite (x - x is 0 for a finite x, NaN for an infinity)
            return [(self.name, f"(v[{i}] if v[{i}] != v[{i}] or v[{i}] - v[{i}] == 0.0 else {me}.infinite(what))")]
        return [(self.name, f"v[{i}]")]

    def infinite(self, what: str):
        raise WireError(f"{what}: {self.name} is infinite")

    def describe(self) -> str:
        return "f64" + ("" if self.allow == "finite" else f" ({self.allow})")


class Vector(Spec):
    """``n`` float64 in ``unit``: a ``numpy`` array when the field is annotated ``np.ndarray``, else a tuple.

    ``allow``, ``lo``, ``hi`` as :class:`Float`, for every element.
    """

    def __init__(self, n: int, unit: str, *, allow: str = "finite", lo: float | None = None,
                 hi: float | None = None) -> None:
        if allow not in _ALLOW:
            raise ValueError(f"allow {allow!r}, one of {_ALLOW}")
        self.codes, self.shape = f"{n}d", (n,)
        self.unit, self.allow, self.lo, self.hi = unit, allow, lo, hi
        self.array = False

    def bind(self, name: str, annotation: Any) -> "Spec":
        s = super().bind(name, annotation)
        s.array = annotation is np.ndarray
        return s

    def pack(self, value) -> tuple:
        vals = value.tolist() if isinstance(value, np.ndarray) else tuple(value)
        if len(vals) != self.shape[0]:
            raise WireError(f"{self.name}: {len(vals)} values, expected {self.shape[0]}")
        return vals

    def unpack(self, vals: tuple, what: str):
        _value_check(self, vals, what)
        return np.array(vals) if self.array else tuple(vals)

    def enc_code(self, src: str, me: str) -> str:
        # the struct pack refuses a vector of the wrong length (its value count no longer matches)
        return f"*({src}.tolist() if {src}.__class__ is _ndarray else {src})"

    def dec_code(self, i: int, j: int, me: str) -> list[tuple[str, str]]:
        if self.allow != "nan" and self.lo is None and self.hi is None:
            return [(self.name, f"_np_array(v[{i}:{j}])" if self.array else f"v[{i}:{j}]")]
        return super().dec_code(i, j, me)

    def describe(self) -> str:
        return f"f64[{self.shape[0]}]" + ("" if self.allow == "finite" else f" ({self.allow})")


class Bool(Spec):
    """A boolean in one byte (any non-zero byte is true)."""

    codes = "B"

    def pack(self, value) -> tuple:
        return (bool(value),)

    def unpack(self, vals: tuple, what: str):
        return bool(vals[0])

    def enc_code(self, src: str, me: str) -> str:
        return f"bool({src})"

    def dec_code(self, i: int, j: int, me: str) -> list[tuple[str, str]]:
        return [(self.name, f"(v[{i}] != 0)")]

    def describe(self) -> str:
        return "bool (u8)"


class Enum(Spec):
    """A member of the ``IntEnum`` ``cls`` by its value; an unknown value is refused."""

    def __init__(self, cls: type, code: str = "B") -> None:
        self.cls, self.codes = cls, code
        self.members = {int(m): m for m in cls}

    def pack(self, value) -> tuple:
        return (int(value),)

    def unpack(self, vals: tuple, what: str):
        m = self.members.get(vals[0])
        return m if m is not None else self.unknown(vals[0], what)

    def unknown(self, value, what: str):
        raise WireError(f"{what}: unknown {self.name} {value}")

    def enc_code(self, src: str, me: str) -> str:
        return f"int({src})"

    def dec_code(self, i: int, j: int, me: str) -> list[tuple[str, str]]:
        return [(self.name, f"({me}.members[v[{i}]] if v[{i}] in {me}.members else {me}.unknown(v[{i}], what))")]

    def describe(self) -> str:
        return f"{self.cls.__name__} (u{8 * struct.calcsize(self.codes)})"


class Flags(Spec):
    """A bit word of the ``IntFlag`` ``cls``: bits it does not define are refused."""

    def __init__(self, cls: type, code: str = "H") -> None:
        self.cls, self.codes = cls, code
        self.known = sum(int(f) for f in cls)
        self.mask = (1 << (8 * struct.calcsize(code))) - 1

    def pack(self, value) -> tuple:
        return (int(value) & self.mask,)

    def unpack(self, vals: tuple, what: str):
        if vals[0] & ~self.known:
            raise WireError(f"{what}: unknown {self.name} {vals[0]:#x}")
        return self.cls(vals[0])

    def enc_code(self, src: str, me: str) -> str:
        return f"(int({src}) & {self.mask})"

    def describe(self) -> str:
        return f"{self.cls.__name__} (u{8 * struct.calcsize(self.codes)} bits)"


class Text(Spec):
    """UTF-8 text of at most ``limit`` bytes after a ``u16`` length; longer text is cut at the last
    whole character that fits (so what is sent always decodes)."""

    tail = True

    def __init__(self, limit: int) -> None:
        self.limit = limit

    def encode_value(self, value, parts: list) -> None:
        b = value.encode("utf-8")
        if len(b) > self.limit:
            b = b[: self.limit].decode("utf-8", "ignore").encode("utf-8")
        parts.append(_U16.pack(len(b)))
        parts.append(b)

    def decode_value(self, buf, off: int, what: str) -> tuple[str, int]:
        if off + 2 > len(buf):
            raise WireError(f"{what}: truncated text")
        (n,) = _U16.unpack_from(buf, off)
        off += 2
        if off + n > len(buf):
            raise WireError(f"{what}: truncated text")
        try:
            return bytes(buf[off: off + n]).decode("utf-8"), off + n
        except UnicodeDecodeError as exc:
            raise WireError(f"{what}: text is not utf-8") from exc

    def write_tail(self, value, parts: list) -> None:
        self.encode_value(value, parts)

    def read_tail(self, buf, off: int, kw: dict, what: str):
        return self.decode_value(buf, off, what)

    def describe(self) -> str:
        return f"text <= {self.limit} B"


class _RecordElement(Spec):
    """A record (a class with a :class:`Codec`) as an element: written where it stands."""

    def __init__(self, cls: type) -> None:
        self.cls = cls
        self.codec = codec_of(cls)

    def encode_value(self, value, parts: list) -> None:
        parts.append(self.codec.encode(value))

    def decode_value(self, buf, off: int, what: str):
        return self.codec.read(buf, off, what)

    def describe(self) -> str:
        return self.cls.__name__


class Via(Spec):
    """A value laid out as the record ``cls``: ``to_record(value)`` makes the record, ``from_record(r)``
    the value back (an element whose public form is a plain tuple but whose bytes are a record's)."""

    def __init__(self, cls: type, to_record, from_record) -> None:
        self.cls, self.to_record, self.from_record = cls, to_record, from_record
        self.codec = codec_of(cls)

    def encode_value(self, value, parts: list) -> None:
        parts.append(self.codec.encode(self.to_record(value)))

    def decode_value(self, buf, off: int, what: str):
        rec, off = self.codec.read(buf, off, what)
        return self.from_record(rec), off

    def describe(self) -> str:
        return self.cls.__name__.lstrip("_")


class Group(Spec):
    """A plain tuple of values, each as its spec, written one after the other (a :class:`Many` element)."""

    def __init__(self, *specs: Spec) -> None:
        self.specs = specs

    def encode_value(self, value, parts: list) -> None:
        if len(value) != len(self.specs):
            raise WireError(f"{self.name}: {len(value)} values, expected {len(self.specs)}")
        for spec, v in zip(self.specs, value):
            spec.encode_value(v, parts)

    def decode_value(self, buf, off: int, what: str):
        out = []
        for spec in self.specs:
            v, off = spec.decode_value(buf, off, what)
            out.append(v)
        return tuple(out), off

    def describe(self) -> str:
        return "(" + ", ".join(s.describe() for s in self.specs) + ")"


class Many(Spec):
    """A tuple of elements: its count in the head (``u16``), the elements in the tail.

    ``element``: a record class, a fixed-size spec (e.g. ``Vector(3, "m")``: each element a tuple) or a
    :class:`Group`; ``max``: the most elements either way (more is refused).
    """

    tail = True

    def __init__(self, element, max: int | None = None, count: str = "H") -> None:
        self.element = element if isinstance(element, Spec) else _RecordElement(element)
        self.max, self.codes = max, count
        self.limit = (1 << (8 * struct.calcsize(count))) - 1 if max is None else max
        self.unit = self.element.unit

    def pack(self, value) -> tuple:
        return (self.count(value),)

    def count(self, value) -> int:
        if len(value) > self.limit:
            raise WireError(f"{len(value)} {self.name}, at most {self.limit}")
        return len(value)

    def enc_code(self, src: str, me: str) -> str:
        return f"{me}.count({src})"

    def unpack(self, vals: tuple, what: str):
        if vals[0] > self.limit:
            raise WireError(f"{what}: {vals[0]} {self.name}, at most {self.limit}")
        return vals[0]

    def write_tail(self, value, parts: list) -> None:
        enc = self.element.encode_value
        for v in value:
            enc(v, parts)

    def read_tail(self, buf, off: int, kw: dict, what: str):
        dec = self.element.decode_value
        out = []
        for i in range(kw[self.name]):  # the count, read in the head
            v, off = dec(buf, off, f"{what} {self.name}[{i}]")
            out.append(v)
        return tuple(out), off

    def describe(self) -> str:
        return f"u16 count + {self.element.describe()} each" + ("" if self.max is None else f" (<= {self.max})")


class OptionalFloat(Spec):
    """A float64 that is there when the boolean field ``flag`` is true: NaN on the wire when it is not.

    Decoding sets ``flag`` from whether the value is NaN and the field to ``absent`` when it is;
    an infinity is refused.
    """

    codes = "d"

    def __init__(self, unit: str, flag: str, absent: float = 0.0) -> None:
        self.unit, self.flag, self.absent = unit, flag, absent

    def covers(self) -> tuple[str, ...]:
        return (self.name, self.flag)

    def pack(self, value) -> tuple:
        return (value,)

    def unpack(self, vals: tuple, what: str):
        if math.isinf(vals[0]):
            raise WireError(f"{what}: {self.name} is infinite")
        return vals[0]

    def value(self, v: float, what: str) -> float:
        if math.isinf(v):
            raise WireError(f"{what}: {self.name} is infinite")
        return v if v == v else self.absent

    def enc_code(self, src: str, me: str) -> str:
        return f"({src} if o.{self.flag} else _nan)"

    def dec_code(self, i: int, j: int, me: str) -> list[tuple[str, str]]:
        return [(self.flag, f"(v[{i}] == v[{i}])"), (self.name, f"{me}.value(v[{i}], what)")]

    def describe(self) -> str:
        return f"f64 (NaN: no {self.name}, {self.flag} false)"


class Codec:
    """The encoder and decoder of one record class, made from its annotations (module docstring).

    The functions are generated once per record (Python source built from the
    specs, as :mod:`dataclasses` builds ``__init__``), so a record costs what a
    hand-written ``struct`` pack and unpack would.

    Attributes
    ----------
    head : struct.Struct
        The head's format (the whole body of a record without texts or :class:`Many`).
    specs : tuple of Spec
        The bound specs, in declaration order.
    encode : callable(obj) -> bytes
        The body of a record (no header).
    read : callable(buf, off, what) -> (obj, off)
        The record at ``off`` in ``buf`` and the offset after it.
    decode : callable(body, what=None) -> obj
        The record whose body is exactly ``body``; :class:`WireError` for anything else.
    encode_message, decode_message : callable
        The same for a payload that starts with a prefix (see :meth:`frame`).
    source : str
        The generated functions' Python source.
    """

    def __init__(self, cls: type) -> None:
        if not dataclasses.is_dataclass(cls):
            raise TypeError(f"{cls.__name__}: a wire record is a dataclass")
        hints = typing.get_type_hints(cls, include_extras=True)
        specs, covered, plain = [], set(), []
        for f in dataclasses.fields(cls):
            hint = hints[f.name]
            spec = None
            if typing.get_origin(hint) is Annotated:
                spec = next((m for m in hint.__metadata__ if isinstance(m, Spec)), None)
            if spec is None:
                plain.append(f.name)
                continue
            spec = spec.bind(f.name, typing.get_args(hint)[0])
            specs.append(spec)
            covered.update(spec.covers())
        missing = [n for n in plain if n not in covered]
        if missing:
            raise TypeError(f"{cls.__name__}: fields {missing} have no wire spec")
        self.cls = cls
        self.specs = tuple(specs)
        self.head = struct.Struct("<" + "".join(s.codes for s in specs))
        self.prefix = b""
        self._bad_prefix = None
        self.source = self._generate()

    def _generate(self) -> str:
        cls, size = self.cls, self.head.size
        ns = {"_pack": self.head.pack, "_unpack_from": self.head.unpack_from, "_cls": cls, "WireError": WireError,
              "_all_finite": all_finite, "_nan": math.nan, "_np_array": np.array, "_ndarray": np.ndarray,
              "_struct_error": struct.error}
        enc, dec, finite, tails, i = [], [], [], [], 0
        for k, s in enumerate(self.specs):
            me = f"_s{k}"
            ns[me] = s
            if s.codes:
                n = s.n
                enc.append(s.enc_code(f"o.{s.name}", me))
                dec.extend(s.dec_code(i, i + n, me))
                if getattr(s, "allow", None) == "finite":
                    finite.extend(range(i, i + n))
                i += n
            if s.tail:
                tails.append((s.name, me))
        name = cls.__name__
        check = getattr(cls, "check_wire", None)
        ns["_check"] = check
        ns["_prefix"] = self.prefix
        ns["_bad_prefix"] = self._bad_prefix
        lines = []
        for fn, prefix in (("encode", ""), ("encode_message", "_prefix + ")):
            lines += [f"def {fn}(o):", "    try:"]
            if "check_encode" in dir(cls):
                lines.append("        o.check_encode()")
            lines.append(f"        head = {prefix}_pack({', '.join(enc)})")
            if tails:
                lines.append("        parts = [head]")
                lines += [f"        {me}.write_tail(o.{n}, parts)" for n, me in tails]
                lines.append("        return b''.join(parts)")
            else:
                lines.append("        return head")
            lines += ["    except (WireError, _struct_error) as exc:",
                      f"        raise WireError(f'{name}: {{exc}}') from None", ""]
        body: list[str] = ["    v = _unpack_from(buf, off)"]
        if finite:
            runs, start, prev = [], finite[0], finite[0]
            for k in finite[1:] + [None]:
                if k != prev + 1:
                    runs.append(f"v[{start}:{prev + 1}]")
                    start = k
                prev = k if k is not None else prev
            body += [f"    if not _all_finite({' + '.join(runs)}):",
                     "        raise WireError(f'{what}: non-finite or out-of-range value')"]
        args = ", ".join(f"{kw}={expr}" for kw, expr in dec)
        if not tails and check is None:
            make = [f"    return _cls({args}), end"]
        else:
            make = [f"    kw = dict({args})", "    off = end"]
            make += [f"    kw['{n}'], off = {me}.read_tail(buf, off, kw, what)" for n, me in tails]
            if check is not None:
                make.append("    _check(kw, what)")
            make.append("    return _cls(**kw), off")
        lines += ["def read(buf, off, what):", f"    end = off + {size}", "    if end > len(buf):",
                  f"        raise WireError(f'{{what}}: truncated ({{len(buf) - off}} bytes, the head alone is {size})')"]
        lines += body + make
        p = len(self.prefix)
        for fn, start in (("decode", 0), ("decode_message", p)):
            lines += ["", f"def {fn}(buf, what='{name}'):"]
            if start:
                lines += [f"    if buf[:{p}] != _prefix:", "        _bad_prefix(buf)"]
            if not tails:  # the whole body is the head: read it here, one call fewer
                lines += [f"    if len(buf) != {start + size}:",
                          f"        raise WireError(f'{{what}}: body is {{len(buf) - {start}}} bytes, expected {size}'"
                          f" + (' (trailing bytes)' if len(buf) > {start + size} else ''))",
                          f"    off, end = {start}, {start + size}"]
                lines += body + [m.replace(", end", "").replace(", off", "") if m.startswith("    return") else m
                                 for m in make]
            else:
                lines += [f"    obj, off = read(buf, {start}, what)", "    if off != len(buf):",
                          "        raise WireError(f'{what}: {len(buf) - off} trailing bytes')", "    return obj"]
        source = "\n".join(lines) + "\n"
        exec(compile(source, f"<wire codec of {name}>", "exec"), ns)  # noqa: S102 (our own generated code)
        self.encode, self.read, self.decode = ns["encode"], ns["read"], ns["decode"]
        self.encode_message, self.decode_message = ns["encode_message"], ns["decode_message"]
        return source

    def frame(self, prefix: bytes, bad_prefix) -> None:
        """Make :attr:`encode_message` / :attr:`decode_message` for payloads that start with ``prefix``.

        ``bad_prefix(buf)`` raises the :class:`WireError` for a payload whose first bytes are not it
        (the header's owner, :mod:`controller.transport.wire`, says what is wrong with them).
        """
        self.prefix, self._bad_prefix = prefix, bad_prefix
        self.source = self._generate()


_CODECS: dict[type, Codec] = {}


def codec_of(cls: type) -> Codec:
    """The :class:`Codec` of record class ``cls`` (made on first use)."""
    c = _CODECS.get(cls)
    if c is None:
        c = _CODECS[cls] = Codec(cls)
    return c


def layout(cls: type) -> list[tuple[str, str, str, str, str]]:
    """``(field, wire type, shape, unit, part)`` of each field of record ``cls`` in declaration order.

    ``part`` is where its bytes are: ``head``, ``tail`` or ``count in the head, elements in the tail``.
    """
    rows = []
    for s in codec_of(cls).specs:
        part = "count in the head, elements in the tail" if s.codes and s.tail else ("tail" if s.tail else "head")
        rows.append((s.name, s.describe(), "x".join(map(str, s.shape)) or "1", s.unit, part))
    return rows
