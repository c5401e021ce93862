"""When telemetry is sent: each stream's rate on each link, and the requests that change it.

Each stream (:data:`link.streams.messages.STREAMS`) has a default rate. Rates
change with SET_MESSAGE_INTERVAL (per message, MAVLink's current way; the
command handler calls :meth:`Streams.set_interval`) and with
REQUEST_DATA_STREAM (per MAV_DATA_STREAM group, the older way MAVProxy still
uses), **for the link the request came in on only** (:class:`link.endpoints.Link`),
as PX4 configures the streams of the one mavlink instance that received the
request: one ground station's request never changes what another receives
(nor makes the adapter send more to it). Rates are per wall-clock second,
whatever the simulation speed. A stream that falls behind (a busy loop, a
flood of input) skips ahead instead of bursting. A stream due on several links
at once is built once and sent to each.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable

from pymavlink.dialects.v20 import common as mavlink

from link.context import Address, LinkContext
from link.streams.messages import BY_ID, STREAMS, StreamMessages

__all__ = ["Streams", "MAX_RATE_HZ"]

M = mavlink
MAX_RATE_HZ = 200.0  # a faster request is clamped to this
STAGGER_S = 0.01  # first sends of the streams of a new link this far apart


class Streams:
    """When each stream is sent on each link: rates, the schedule, requests to change them.

    Parameters
    ----------
    ctx : LinkContext
    messages : StreamMessages
        What each stream sends.
    links : callable
        ``links()``: the endpoints now (:meth:`link.endpoints.Endpoints.all`).
    send_to : callable
        ``send_to(msg, links)``: pack, record and send ``msg`` to those links only.
    link_of : callable
        ``link_of(addr)``: the endpoint at a ground station's address, or None.
    """

    def __init__(self, ctx: LinkContext, messages: StreamMessages, *, links: Callable[[], list],
                 send_to: Callable[[Any, list], None], link_of: Callable[[Address], Any]) -> None:
        self.ctx = ctx
        self._links, self._send_to, self._link_of = links, send_to, link_of
        self.default: dict[str, float | None] = {n: 1.0 / s.default_hz for n, s in STREAMS.items()}
        self._iv: dict[Any, dict[str, float | None]] = {}  # link -> the intervals its requests set
        self._due: dict[Any, dict[str, float]] = {}  # link -> stream -> next send (monotonic)
        self._builders: dict[str, Callable[[], list]] = {n: messages.builder(n) for n in STREAMS}
        self.sent: dict[str, int] = {n: 0 for n in STREAMS}

    # ---------------------------------------------------------------- rates
    def interval(self, link, name: str) -> float | None:
        """Seconds between two ``name`` on ``link`` (None: off)."""
        return self._iv.get(link, {}).get(name, self.default[name])

    def _due_of(self, link, now: float) -> dict[str, float]:
        due = self._due.get(link)
        if due is None:  # a new link: stagger its first sends
            due = self._due[link] = {n: now + STAGGER_S * i for i, n in enumerate(STREAMS)}
        return due

    def _set(self, link, name: str, iv: float | None) -> None:
        if link is None:  # not asked over a link: the default of every link
            self.default[name] = iv
            for due in self._due.values():
                due[name] = time.monotonic()
            return
        self._iv.setdefault(link, {})[name] = iv
        self._due_of(link, time.monotonic())[name] = time.monotonic()

    # ----------------------------------------------------------------- timing
    def _live(self) -> list:
        links = self._links()
        if len(self._due) > len(links):  # forget the links that are gone
            keep = set(links)  # links hash by identity
            for table in (self._due, self._iv):
                for k in [k for k in table if k not in keep]:
                    del table[k]
        return links

    def next_deadline(self) -> float:
        """Monotonic time of the next stream due on any link (the adapter sleeps until then at most)."""
        now = time.monotonic()
        best = now + 1.0
        for link in self._live():
            due = self._due_of(link, now)
            for n in STREAMS:
                if self.interval(link, n) is not None and due[n] < best:
                    best = due[n]
        return best

    def tick(self, now: float) -> None:
        """Send every stream that is due, each to the links it is due on."""
        links = self._live()
        for n in STREAMS:
            targets = []
            for link in links:
                iv = self.interval(link, n)
                due = self._due_of(link, now)
                if iv is None or now < due[n]:
                    continue
                nxt = due[n] + iv
                due[n] = nxt if nxt > now else now + iv  # skip ahead rather than burst
                targets.append(link)
            if targets:
                msgs = self._builders[n]()
                for m in msgs:
                    self._send_to(m, targets)
                self.sent[n] += len(msgs)

    def send_now(self, name: str) -> bool:
        """Send stream ``name`` now, out of its schedule (``ctx.send``: to the asker when answering);
        False when it had nothing to send."""
        msgs = self._builders[name]()
        for m in msgs:
            self.ctx.send(m)
        self.sent[name] += len(msgs)
        return bool(msgs)

    # --------------------------------------------------------------- requests
    def set_interval(self, msg_id: int, interval_us: float, link=None) -> int:
        """SET_MESSAGE_INTERVAL semantics on ``link`` (None: every link's default); returns a MAV_RESULT."""
        name = BY_ID.get(int(msg_id)) if math.isfinite(msg_id) else None
        if name is None:
            return M.MAV_RESULT_UNSUPPORTED
        if not math.isfinite(interval_us):
            return M.MAV_RESULT_DENIED
        if interval_us == -1:
            iv = None
        elif interval_us == 0:
            iv = 1.0 / STREAMS[name].default_hz
        elif interval_us > 0:
            iv = max(interval_us * 1e-6, 1.0 / MAX_RATE_HZ)
        else:
            return M.MAV_RESULT_DENIED
        self._set(link, name, iv)
        return M.MAV_RESULT_ACCEPTED

    def get_interval_us(self, msg_id: int, link=None) -> int | None:
        """Current interval on ``link`` (us; -1 disabled) or None when the id is not streamed."""
        name = BY_ID.get(msg_id)
        if name is None:
            return None
        iv = self.interval(link, name) if link is not None else self.default[name]
        return -1 if iv is None else int(round(iv * 1e6))

    def handle_request_data_stream(self, msg, addr: Address) -> None:
        """REQUEST_DATA_STREAM: set (or stop) every stream of a MAV_DATA_STREAM group on the asker's link."""
        link = self._link_of(addr)
        if link is None:
            return
        rate = msg.req_message_rate
        for name, spec in STREAMS.items():
            if spec.group is None:
                continue
            if msg.req_stream_id not in (M.MAV_DATA_STREAM_ALL, spec.group):
                continue
            if msg.start_stop == 0 or rate == 0:
                self._set(link, name, None)
            else:
                self._set(link, name, max(1.0 / rate, 1.0 / MAX_RATE_HZ))
