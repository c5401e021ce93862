"""When telemetry is sent: each stream's rate, and the requests that change it.

Each stream (:data:`link.streams.messages.STREAMS`) has a default rate. Rates
change with SET_MESSAGE_INTERVAL (per message, MAVLink's current way; the
command handler calls :meth:`Streams.set_interval`) and with
REQUEST_DATA_STREAM (per MAV_DATA_STREAM group, the older way MAVProxy still
uses). Rates are per wall-clock second, whatever the simulation speed. A
stream that falls behind (a busy loop, a flood of input) skips ahead instead
of bursting.
"""

from __future__ import annotations

import math
import time
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink

from link.context import Address, LinkContext
from link.streams.messages import BY_ID, STREAMS, StreamMessages

__all__ = ["Streams", "MAX_RATE_HZ"]

M = mavlink
MAX_RATE_HZ = 200.0  # a faster request is clamped to this


class Streams:
    """When each stream is sent: rates per stream, the schedule, requests to change them.

    Parameters
    ----------
    ctx : LinkContext
    messages : StreamMessages
        What each stream sends.
    """

    def __init__(self, ctx: LinkContext, messages: StreamMessages) -> None:
        self.ctx = ctx
        now = time.monotonic()
        self.interval: dict[str, float | None] = {n: 1.0 / s.default_hz for n, s in STREAMS.items()}
        # Stagger first sends so a second's worth of streams doesn't leave in one burst.
        self.due: dict[str, float] = {n: now + 0.01 * i for i, n in enumerate(STREAMS)}
        self._builders: dict[str, Callable[[], list]] = {n: messages.builder(n) for n in STREAMS}
        self.sent: dict[str, int] = {n: 0 for n in STREAMS}

    # ----------------------------------------------------------------- timing
    def next_deadline(self) -> float:
        """Monotonic time of the next stream due (the adapter sleeps until then at most)."""
        live = [self.due[n] for n, iv in self.interval.items() if iv is not None]
        return min(live) if live else time.monotonic() + 1.0

    def tick(self, now: float) -> None:
        """Send every stream that is due (one that fell behind skips ahead rather than bursting)."""
        for n, iv in self.interval.items():
            if iv is None or now < self.due[n]:
                continue
            nxt = self.due[n] + iv
            self.due[n] = nxt if nxt > now else now + iv  # skip ahead rather than burst
            self.send_now(n)

    def send_now(self, name: str) -> bool:
        """Send stream ``name`` now, out of its schedule; False when it had nothing to send."""
        msgs = self._builders[name]()
        for m in msgs:
            self.ctx.send(m)
        self.sent[name] += len(msgs)
        return bool(msgs)

    def set_interval(self, msg_id: int, interval_us: float) -> int:
        """SET_MESSAGE_INTERVAL semantics; returns a MAV_RESULT."""
        name = BY_ID.get(int(msg_id)) if math.isfinite(msg_id) else None
        if name is None:
            return M.MAV_RESULT_UNSUPPORTED
        if not math.isfinite(interval_us):
            return M.MAV_RESULT_DENIED
        if interval_us == -1:
            self.interval[name] = None
        elif interval_us == 0:
            self.interval[name] = 1.0 / STREAMS[name].default_hz
        elif interval_us > 0:
            self.interval[name] = max(interval_us * 1e-6, 1.0 / MAX_RATE_HZ)
        else:
            return M.MAV_RESULT_DENIED
        self.due[name] = time.monotonic()
        return M.MAV_RESULT_ACCEPTED

    def get_interval_us(self, msg_id: int) -> int | None:
        """Current interval (us; -1 disabled) or None when the id is not streamed."""
        name = BY_ID.get(msg_id)
        if name is None:
            return None
        iv = self.interval[name]
        return -1 if iv is None else int(round(iv * 1e6))

    def handle_request_data_stream(self, msg, addr: Address) -> None:
        """REQUEST_DATA_STREAM: set (or stop) every stream of a MAV_DATA_STREAM group."""
        rate = msg.req_message_rate
        for name, spec in STREAMS.items():
            if spec.group is None:
                continue
            if msg.req_stream_id not in (M.MAV_DATA_STREAM_ALL, spec.group):
                continue
            if msg.start_stop == 0 or rate == 0:
                self.interval[name] = None
            else:
                self.interval[name] = max(1.0 / rate, 1.0 / MAX_RATE_HZ)
                self.due[name] = time.monotonic()
