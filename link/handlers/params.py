"""The parameter protocol, served from the controller's and the simulator's parameter tables.

The controller owns its parameters (gains, ESO bandwidths, the PX4-named
flight and failsafe settings; :func:`controller.params.param_table`), the
simulator its own (the battery pack and PX4's ``SIM_BAT_*``); the adapter
holds no copy it would have to keep in sync. Each request becomes a
:class:`controller.transport.wire.ParamRequest` query: PARAM_REQUEST_LIST and
PARAM_REQUEST_READ (by index or by name) fetch both tables, the controller's
first (so indices and the count are always theirs; a simulator that does not
answer leaves its part out), PARAM_SET sets one value where it lives, which
takes effect in the running process.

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
        self._sim_names: set[str] = set()  # the names the simulator serves
        self._ctl_table: list[tuple[str, float]] = []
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
        self._waiting.append(self.ctx.bind(then))  # each answers its own asker, not the first one's
        if self._fetching:
            return
        if self.ctx.remote is None:
            self._finish(None, "no controller link")
            return
        self._fetching = True
        self.ctx.remote.request(wire.ParamRequest(wire.ParamOp.LIST).encode(), self._fetched)

    @staticmethod
    def _table_of(payload: bytes | None, err: str) -> tuple[list[tuple[str, float]] | None, str]:
        if payload is None:
            return None, err
        try:
            rep = wire.ParamReply.decode(payload)
        except wire.WireError as exc:
            return None, f"bad reply ({exc})"
        if rep.result != Result.ACCEPTED:
            return None, rep.text or rep.result.name
        return [(n, float(v)) for n, v in rep.params], ""

    def _fetched(self, payload: bytes | None, err: str) -> None:
        """The controller's table came (or not): now the simulator's."""
        table, err = self._table_of(payload, err)
        if table is None:
            self._fetching = False
            self._finish(None, err)
            return
        self._ctl_table = table
        self.ctx.remote.request(wire.ParamRequest(wire.ParamOp.LIST).encode(), self._fetched_sim, sim=True)

    def _fetched_sim(self, payload: bytes | None, err: str) -> None:
        self._fetching = False
        sim, _ = self._table_of(payload, err)
        ours = {n for n, _ in self._ctl_table}
        sim = [(n, v) for n, v in (sim or []) if n not in ours]
        self._sim_names = {n for n, _ in sim}
        self.table = self._ctl_table + sim
        self._finish(self.table, "")

    def _ask(self, req: wire.ParamRequest, done) -> None:
        """``req`` to whichever process serves its name: the controller, or the simulator when the controller
        does not know it (a set before any list, as MAVSDK does)."""
        if req.name in self._sim_names:
            self.ctx.remote.request(req.encode(), done, sim=True)
            return

        def from_controller(payload: bytes | None, err: str) -> None:
            unknown = False
            if payload is not None:
                try:
                    unknown = wire.ParamReply.decode(payload).result == Result.UNKNOWN
                except wire.WireError:
                    unknown = False
            if not unknown:
                done(payload, err)
                return

            def from_sim(payload2: bytes | None, err2: str) -> None:
                ok = False
                if payload2 is not None:
                    try:
                        ok = wire.ParamReply.decode(payload2).result != Result.UNKNOWN
                    except wire.WireError:
                        ok = False
                if ok:
                    self._sim_names.add(req.name)
                done(payload2 if ok else payload, err2 if ok else err)

            self.ctx.remote.request(req.encode(), from_sim, sim=True)

        self.ctx.remote.request(req.encode(), from_controller)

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

        self._ask(wire.ParamRequest(wire.ParamOp.SET, name, value), done)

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

        self._ask(wire.ParamRequest(wire.ParamOp.GET, name), done)
