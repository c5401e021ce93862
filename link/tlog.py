"""Telemetry log: every MAVLink frame in and out, as a ``.tlog``.

The format is the one MAVProxy and Mission Planner write and pymavlink's
``mavlogdump.py`` reads: for each frame, an 8-byte big-endian timestamp
(microseconds since the Unix epoch, wall clock) followed by the raw frame.
The file is bounded (``max_bytes``): when full, recording stops and
:attr:`TlogWriter.full` turns true, so a flood cannot fill the disk.
"""

from __future__ import annotations

import struct
import time
from pathlib import Path

__all__ = ["TlogWriter"]

_STAMP = struct.Struct(">Q")


class TlogWriter:
    """Append-only ``.tlog`` writer with a size limit."""

    def __init__(self, path: str | Path, max_bytes: int = 512 * 1024 * 1024) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "ab", buffering=64 * 1024)
        self.max_bytes = int(max_bytes)
        self.written = self.path.stat().st_size
        self.frames = 0
        self.full = False
        self._last_flush = time.monotonic()

    def write(self, frame: bytes, t_us: int | None = None) -> None:
        """Record one raw frame (stamped now unless ``t_us`` is given)."""
        if self.full or self._f.closed:
            return
        if self.written + 8 + len(frame) > self.max_bytes:
            self.full = True
            self._f.flush()
            return
        if t_us is None:
            t_us = time.time_ns() // 1000
        self._f.write(_STAMP.pack(t_us))
        self._f.write(frame)
        self.written += 8 + len(frame)
        self.frames += 1

    def tick(self) -> None:
        """Flush about once a second (called from the adapter loop)."""
        now = time.monotonic()
        if now - self._last_flush >= 1.0 and not self._f.closed:
            self._f.flush()
            self._last_flush = now

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()
