"""The parameter protocol, served from the controller's parameter table.

The controller owns the parameters (gains, ESO bandwidths, vehicle settings;
:func:`controller.params.param_table`); the adapter holds no copy it would have
to keep in sync. Each request becomes a :class:`controller.transport.wire.ParamRequest`
query: PARAM_REQUEST_LIST and PARAM_REQUEST_READ (by index or by name) fetch
the table (so indices and the count are always the controller's), PARAM_SET
sets one value, which takes effect in the running controller.

Every parameter is MAV_PARAM_TYPE_REAL32: tools disagree on how integers are
packed into the float field, reals they all read the same. A float32 from the
ground is handed to the controller as the shortest decimal that rounds to it
(0.1 stays 0.1, not 0.10000000149). A refused set (out of bounds, not finite,
unknown name) is answered as the protocol asks, with the unchanged value
(none for an unknown name), and a STATUSTEXT saying why.
"""

from __future__ import annotations

import logging
import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from controller.model.enums import Result
from controller.transport import wire
from link.context import Address, LinkContext

__all__ = ["Params", "REAL32"]

M = mavlink
REAL32 = M.MAV_PARAM_TYPE_REAL32
MAX_QUEUED_READS = 16  # reads waiting for one table fetch; more are dropped (the client retries)


def _name(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("utf-8", "replace")
    return str(raw).split("\x00", 1)[0][:16]


def _f32_decimal(v: float) -> float:
    """The shortest decimal that rounds to float32 ``v`` (what the user typed, usually)."""
    return float(str(np.float32(v)))


class Params:
    """PARAM_REQUEST_LIST, PARAM_REQUEST_READ and PARAM_SET, answered from the controller's table."""

    def __init__(self, ctx: LinkContext) -> None:
        self.ctx = ctx
        self.table: list[tuple[str, float]] | None = None  # last fetched, for indices
        self._fetching = False
        self._waiting: list = []  # callbacks waiting for the fetch in flight

    def invalidate(self) -> None:
        """Forget the table fetched last (a new controller may number its parameters otherwise)."""
        self.table = None

    # ------------------------------------------------------------- plumbing
    def _fetch(self, then) -> None:
        """Fetch the table, then ``then(table or None)``; concurrent callers share one query."""
        if len(self._waiting) >= MAX_QUEUED_READS:
            return
        self._waiting.append(then)
        if self._fetching:
            return
        if self.ctx.remote is None:
            self._finish(None, "no controller link")
            return
        self._fetching = True
        self.ctx.remote.request(wire.ParamRequest(wire.ParamOp.LIST).encode(), self._fetched)

    def _fetched(self, payload: bytes | None, err: str) -> None:
        self._fetching = False
        if payload is None:
            self._finish(None, err)
            return
        try:
            rep = wire.ParamReply.decode(payload)
        except wire.WireError as exc:
            self._finish(None, f"bad reply ({exc})")
            return
        if rep.result != Result.ACCEPTED:
            self._finish(None, rep.text or rep.result.name)
            return
        self.table = [(n, float(v)) for n, v in rep.params]
        self._finish(self.table, "")

    def _finish(self, table, err: str) -> None:
        waiting, self._waiting = self._waiting, []
        if table is None:
            self.ctx.rlog("params", logging.WARNING, "parameters unavailable: %s", err)
            self.ctx.statustext(M.MAV_SEVERITY_WARNING, f"parameters unavailable: {err}")
        for cb in waiting:
            cb(table)

    def _value(self, table, index: int) -> None:
        name, value = table[index]
        self._send_value(name, value, len(table), index)

    def _send_value(self, name: str, value: float, count: int, index: int) -> None:
        self.ctx.send(self.ctx.mav.param_value_encode(name.encode("utf-8")[:16], float(value), REAL32, count, index))

    def _index_of(self, name: str) -> int:
        if self.table is not None:
            for i, (n, _) in enumerate(self.table):
                if n == name:
                    return i
        return 0xFFFF

    # -------------------------------------------------------------- handlers
    def handle_param_request_list(self, m, addr: Address) -> None:
        def send_all(table) -> None:
            if table is None:
                return
            for i in range(len(table)):
                self._value(table, i)

        self._fetch(send_all)

    def handle_param_request_read(self, m, addr: Address) -> None:
        index, name = int(m.param_index), _name(m.param_id)

        def send_one(table) -> None:
            if table is None:
                return
            if index >= 0:
                if index < len(table):
                    self._value(table, index)
                return
            for i, (n, _) in enumerate(table):
                if n == name:
                    self._value(table, i)
                    return
            # Unknown name: the protocol says no answer; the client times out.

        self._fetch(send_one)

    def handle_param_set(self, m, addr: Address) -> None:
        name, value = _name(m.param_id), float(m.param_value)
        if not name:
            return
        if not math.isfinite(value):
            self.ctx.statustext(M.MAV_SEVERITY_WARNING, f"{name}: {value} refused (not finite)")
            self._send_current(name)
            return
        if self.ctx.remote is None:
            self.ctx.statustext(M.MAV_SEVERITY_ERROR, f"{name}: no controller link")
            return
        value = _f32_decimal(value)

        def done(payload: bytes | None, err: str) -> None:
            if payload is None:
                self.ctx.statustext(M.MAV_SEVERITY_ERROR, f"set {name} failed: {err}")
                return
            try:
                rep = wire.ParamReply.decode(payload)
            except wire.WireError as exc:
                self.ctx.statustext(M.MAV_SEVERITY_ERROR, f"set {name}: bad reply ({exc})")
                return
            if rep.result == Result.ACCEPTED:
                for n, v in rep.params:
                    if self.table is not None:
                        i = self._index_of(n)
                        if i != 0xFFFF:
                            self.table[i] = (n, float(v))
                    count = len(self.table) if self.table is not None else len(rep.params)
                    self._send_value(n, v, count, self._index_of(n))
                return
            why = rep.text or rep.result.name.lower()
            self.ctx.statustext(M.MAV_SEVERITY_WARNING, f"{name}={value:g} refused: {why}")
            if rep.result != Result.UNKNOWN:
                self._send_current(name)

        self.ctx.remote.request(wire.ParamRequest(wire.ParamOp.SET, name, value).encode(), done)

    def _send_current(self, name: str) -> None:
        """PARAM_VALUE with the value the controller holds (after a refused set)."""
        if self.ctx.remote is None:
            return

        def done(payload: bytes | None, err: str) -> None:
            if payload is None:
                return
            try:
                rep = wire.ParamReply.decode(payload)
            except wire.WireError:
                return
            if rep.result != Result.ACCEPTED:
                return
            for n, v in rep.params:
                count = len(self.table) if self.table is not None else 0xFFFF
                self._send_value(n, v, count, self._index_of(n))

        self.ctx.remote.request(wire.ParamRequest(wire.ParamOp.GET, name).encode(), done)
