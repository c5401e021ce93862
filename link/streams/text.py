"""STATUSTEXT: a line for the ground station, chunked as MAVLink 2 says and rate-limited against floods.

A text longer than the 50 bytes of one STATUSTEXT goes out in chunks that
share a non-zero ``id`` (``chunk_seq`` 0, 1, ...), at most 20 chunks (1000
bytes); a text whose last chunk is full gets an empty one after it, since
the NUL that ends a text must be somewhere (MAVLink's STATUSTEXT, as PX4's
mavlink module sends long texts). A token bucket (20 a second, a burst of 20)
keeps a flood of events from crowding out telemetry: what it drops is logged.
"""

from __future__ import annotations

import logging
import time
from typing import Any, Callable

__all__ = ["StatusText", "chunk", "CHUNK_BYTES", "MAX_CHUNKS"]

log = logging.getLogger("link")

CHUNK_BYTES = 50  # STATUSTEXT.text
MAX_CHUNKS = 20


class StatusText:
    """``statustext(severity, text)``: send ``text`` as STATUSTEXT through ``send`` (module docstring).

    Parameters
    ----------
    mav : pymavlink MAVLink
        The encoder (``statustext_encode``).
    send : callable
        ``send(msg)``: the adapter's send (to the asker while answering, else to every endpoint).
    rlog : callable
        The rate-limited log, for what the bucket drops.
    rate, burst : float
        The bucket: texts per second, and at most this many at once.
    """

    def __init__(self, mav, send: Callable[[Any], None], rlog, rate: float = 20.0, burst: float = 20.0) -> None:
        self.mav, self.send, self.rlog = mav, send, rlog
        self.rate, self.burst = rate, burst
        self._budget = burst
        self._t = time.monotonic()
        self._id = 0

    def __call__(self, severity: int, text: str) -> None:
        now = time.monotonic()
        self._budget = min(self.burst, self._budget + (now - self._t) * self.rate)
        self._t = now
        if self._budget < 1.0:
            self.rlog("statustext", logging.WARNING, "STATUSTEXT suppressed: %s", text)
            return
        self._budget -= 1.0
        log.info("STATUSTEXT %d: %s", severity, text)
        chunks = chunk(text)
        if len(chunks) == 1:
            self.send(self.mav.statustext_encode(severity, chunks[0], 0, 0))
            return
        self._id = self._id % 65535 + 1
        for i, c in enumerate(chunks):
            self.send(self.mav.statustext_encode(severity, c, self._id, i))


def chunk(text: str) -> list[bytes]:
    """The STATUSTEXT chunks of ``text`` (UTF-8, cut at :data:`MAX_CHUNKS` chunks)."""
    data = text.encode("utf-8", "replace")[: CHUNK_BYTES * MAX_CHUNKS]
    chunks = [data[i: i + CHUNK_BYTES] for i in range(0, max(len(data), 1), CHUNK_BYTES)]
    if len(chunks) > 1 and len(chunks[-1]) == CHUNK_BYTES:
        chunks.append(b"")  # MAVLink: a chunk with a NUL ends the text; a full last one would leave it open
    return chunks
