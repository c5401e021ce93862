"""The MAVLink log protocol: the controller's ULog flight logs listed and downloaded, as PX4 serves them.

What QGroundControl's Log Download page and MAVSDK's ``log_files`` plugin
use, answered as PX4's ``mavlink_log_handler.cpp`` answers (v1.15):

- LOG_REQUEST_LIST (start, end): the list is fetched from the controller (a
  :class:`~controller.transport.wire.LogListRequest`: the logs live with the
  process that writes them, which may be on another host) and kept as the
  listing; a LOG_ENTRY per log from ``start`` to ``end`` (clamped to the last),
  ``id`` its index in the listing (oldest first, from 0), ``num_logs`` their
  count, ``last_log_num`` the last id sent, ``time_utc`` (s) when it
  started, ``size`` (bytes) as listed. No logs: one LOG_ENTRY with
  ``num_logs`` 0.
- LOG_REQUEST_DATA (id, ofs, count): ignored without a listing or for an id
  not in it; else the bytes from ``ofs``, at most ``count`` and up to the size
  listed (a log being written grows only past it), stream as LOG_DATA of 90
  bytes each (the last one shorter, ``count`` its length); an ``ofs`` at or
  past the end gets one LOG_DATA with ``count`` 0. A new request replaces the
  one being served (clients ask again for what they missed). The bytes come
  from the controller in blocks (:class:`~controller.transport.wire.LogDataRequest`).
- LOG_REQUEST_END: the transfer stops, the listing is forgotten.
- LOG_ERASE: the controller removes its closed logs; the listing is forgotten.

LOG_DATA go to the ground station that asked and to no other, paced at
:data:`RATE_BPS` by their own token bucket rather than within the answer
budget of :mod:`link.endpoints` (a log is megabytes: within 16 KB/s a
download would take minutes); a transfer stops when its asker has not been
heard for :data:`ASKER_TIMEOUT_S` (ground stations send heartbeats), so a
forged request cannot stream for long.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Callable

from pymavlink.dialects.v20 import common as M

from controller.model.enums import Result
from controller.transport import wire
from link.context import Address, LinkContext

__all__ = ["Logs", "RATE_BPS", "CHUNK", "ASKER_TIMEOUT_S"]

CHUNK = 90  # bytes of log in one LOG_DATA
RATE_BPS = 256 * 1024  # bytes of log per second to the asker
BURST_BYTES = 16 * 1024  # ... and at once
FETCH_BYTES = wire.MAX_LOG_CHUNK // CHUNK * CHUNK  # bytes asked of the controller at once (whole LOG_DATA)
ASKER_TIMEOUT_S = 5.0  # a transfer to a ground station silent this long stops
TICK_S = 0.005  # s between two sends while a transfer runs


@dataclass
class _Transfer:
    addr: Address
    log_id: int
    name: str
    ofs: int  # the next byte to send
    end: int  # one past the last byte to send
    generation: int
    data: bytes = b""  # fetched bytes starting at data_ofs
    data_ofs: int = 0
    fetching: bool = False


class Logs:
    """LOG_REQUEST_LIST, LOG_REQUEST_DATA, LOG_REQUEST_END and LOG_ERASE (module docstring).

    Parameters
    ----------
    ctx : LinkContext
    send_to : callable(msg, addr)
        Send ``msg`` to the endpoint at ``addr`` only, outside the answer budget (LOG_DATA).
    heard : callable(addr) -> float
        When ``addr`` was last heard (monotonic s), or -inf.
    """

    def __init__(self, ctx: LinkContext, send_to: Callable[[object, Address], None],
                 heard: Callable[[Address], float]) -> None:
        self.ctx = ctx
        self._send_to = send_to
        self._heard = heard
        self.listing: list[tuple[str, int, int]] | None = None  # (name, utc s, size) of the last list
        self.transfer: _Transfer | None = None
        self._generation = 0
        self._tokens = float(BURST_BYTES)
        self._t = time.monotonic()

    # ------------------------------------------------------------------ list
    def handle_log_request_list(self, m, addr: Address) -> None:
        """A new listing from the controller, then LOG_ENTRY ``start`` .. ``end``."""
        ctx = self.ctx
        if ctx.remote is None:
            self._send_entries([], m.start, m.end)
            return
        start, end = int(m.start), int(m.end)

        def done(payload: bytes | None, err: str) -> None:
            rep = None
            if payload is not None:
                try:
                    rep = wire.LogListReply.decode(payload)
                except wire.WireError as exc:
                    err = f"bad reply ({exc})"
            if rep is None or rep.result != Result.ACCEPTED:
                ctx.rlog("log-list", logging.WARNING, "log list: %s", err or (rep.text if rep else ""))
                ctx.statustext(M.MAV_SEVERITY_WARNING, f"log list unavailable: {err or rep.text}")
                return
            self.listing = list(rep.entries)
            self._send_entries(self.listing, start, end)

        ctx.remote.request(wire.LogListRequest().encode(), done)

    def _send_entries(self, entries: list, start: int, end: int) -> None:
        mav = self.ctx.mav
        n = len(entries)
        if n == 0:
            self.ctx.send(mav.log_entry_encode(0, 0, 0, 0, 0))
            return
        first = min(start, n - 1)
        last = min(end, n - 1)
        for i in range(first, last + 1):
            _, utc_s, size = entries[i]
            self.ctx.send(mav.log_entry_encode(i, n, last, utc_s, size))

    # ------------------------------------------------------------------ data
    def handle_log_request_data(self, m, addr: Address) -> None:
        """Stream the bytes asked for (module docstring); replaces a transfer in progress."""
        listing = self.listing
        if listing is None or not 0 <= m.id < len(listing):
            return  # PX4: no listing, or no such log
        name, _, size = listing[m.id]
        ofs = int(m.ofs)
        end = min(size, ofs + int(m.count)) if ofs < size else ofs
        self._generation += 1
        self.transfer = _Transfer(addr, int(m.id), name, ofs, end, self._generation)
        if ofs >= end:  # nothing there: one LOG_DATA of count 0 says so
            self._send_to(self.ctx.mav.log_data_encode(m.id, ofs, 0, bytes(CHUNK)), addr)
            self.transfer = None

    def handle_log_request_end(self, m, addr: Address) -> None:
        self.transfer = None
        self.listing = None

    def handle_log_erase(self, m, addr: Address) -> None:
        self.transfer = None
        self.listing = None
        if self.ctx.remote is None:
            return

        def done(payload: bytes | None, err: str) -> None:
            if payload is None:
                self.ctx.statustext(M.MAV_SEVERITY_WARNING, f"log erase: {err}")

        self.ctx.remote.request(wire.LogEraseRequest().encode(), done)

    # ------------------------------------------------------------------ streaming
    def next_deadline(self) -> float:
        """When :meth:`tick` has something to do (monotonic s)."""
        return time.monotonic() + TICK_S if self.transfer is not None else float("inf")

    def tick(self, now: float) -> None:
        """Send what the bucket allows of the transfer in progress; fetch the next block when needed."""
        tr = self.transfer
        self._tokens = min(float(BURST_BYTES), self._tokens + (now - self._t) * RATE_BPS)
        self._t = now
        if tr is None:
            return
        if now - self._heard(tr.addr) > ASKER_TIMEOUT_S:
            self.ctx.rlog("log-asker", logging.INFO, "log download to %s:%d stopped: not heard from", *tr.addr)
            self.transfer = None
            return
        mav = self.ctx.mav
        while tr.ofs < tr.end and self._tokens >= CHUNK:
            need = min(CHUNK, tr.end - tr.ofs)
            k = tr.ofs - tr.data_ofs
            if not (0 <= k and k + need <= len(tr.data)):
                self._fetch(tr)
                return
            piece = tr.data[k:k + need]
            self._send_to(mav.log_data_encode(tr.log_id, tr.ofs, need, piece.ljust(CHUNK, b"\0")), tr.addr)
            tr.ofs += need
            self._tokens -= CHUNK
        if tr.ofs >= tr.end and self.transfer is tr:
            self.transfer = None

    def _fetch(self, tr: _Transfer) -> None:
        """The next block from the controller, from the next byte to send; a shorter one than asked is the
        log's end (PX4 sends what it could read)."""
        if tr.fetching or self.ctx.remote is None:
            return
        tr.fetching = True
        ofs, count = tr.ofs, min(FETCH_BYTES, tr.end - tr.ofs)

        def done(payload: bytes | None, err: str) -> None:
            if self.transfer is None or self.transfer.generation != tr.generation:
                return  # replaced meanwhile
            tr.fetching = False
            rep = None
            if payload is not None:
                try:
                    rep = wire.LogDataReply.decode(payload)
                except wire.WireError as exc:
                    err = f"bad reply ({exc})"
            if rep is None or rep.result != Result.ACCEPTED or rep.offset != ofs:
                self.ctx.statustext(M.MAV_SEVERITY_WARNING, f"log download: {err or (rep.text if rep else '')}")
                self.transfer = None
                return
            tr.data, tr.data_ofs = rep.data, rep.offset
            if len(rep.data) < count:  # the log ends before its listed size
                tr.end = ofs + len(rep.data)
                if tr.end == tr.ofs:
                    self._send_to(self.ctx.mav.log_data_encode(tr.log_id, tr.ofs, 0, bytes(CHUNK)), tr.addr)
                    self.transfer = None

        self.ctx.remote.request(wire.LogDataRequest(tr.name, ofs, count).encode(), done)
