"""The flight logs on disk: their names, the listing the MAVLink log protocol serves, reading, erasing.

PX4's layout (``mavlink_log_handler.cpp`` lists it, ``logger.cpp`` writes it):
``log_dir/YYYY-MM-DD/HH_MM_SS.ulg``, named by the UTC time the log starts
(:func:`log_name`); beside it, the whole run's flight log (``flight.ulg``) when
there is one. :meth:`LogStore.entries` lists them oldest first (their index
is their MAVLink log id), with the UTC start each was written with (from its
name for the logs of an earlier run) and its size; :meth:`LogStore.read`
serves only a listed name (nothing else of the disk), :meth:`LogStore.erase`
removes the closed logs of the folder (a file being written stays: PX4 would
unlink it while its logger writes on).
"""

from __future__ import annotations

import datetime as _dt
import os
from dataclasses import dataclass
from pathlib import Path

__all__ = ["LogStore", "LogEntry", "LogError", "MAX_READ", "utc_from_text", "log_name"]

MAX_READ = 1 << 16  # bytes one read may ask for


class LogError(ValueError):
    """A log request that cannot be served (an unknown name, a bad range): one line."""


@dataclass(frozen=True)
class LogEntry:
    """One log as the MAVLink listing gives it."""

    name: str  # relative to the log folder ("2025-01-01/12_00_00.ulg"), or the flight log's file name
    utc_s: int  # UTC (s) it starts at
    size: int  # bytes written so far


def utc_from_text(text: str) -> int:
    """UTC microseconds of an ISO 8601 time (``2025-01-01T00:00:00Z``; no zone: UTC)."""
    try:
        when = _dt.datetime.fromisoformat(text.strip().replace("Z", "+00:00"))
    except ValueError:
        raise ValueError(f"{text!r}: not an ISO 8601 time (e.g. 2025-01-01T12:00:00Z)") from None
    if when.tzinfo is None:
        when = when.replace(tzinfo=_dt.timezone.utc)
    return int(round(when.timestamp() * 1e6))


def log_name(utc_us: int) -> str:
    """PX4's name of a log starting at ``utc_us``: ``YYYY-MM-DD/HH_MM_SS.ulg``."""
    when = _dt.datetime.fromtimestamp(utc_us // 1_000_000, _dt.timezone.utc)
    return when.strftime("%Y-%m-%d/%H_%M_%S.ulg")


def _utc_of_name(name: str) -> int | None:
    try:
        stem = name.split("/")[-2] + "/" + name.split("/")[-1][:8]
        return int(_dt.datetime.strptime(stem, "%Y-%m-%d/%H_%M_%S").replace(tzinfo=_dt.timezone.utc).timestamp())
    except (ValueError, IndexError):
        return None


class LogStore:
    """The logs of one controller (module docstring).

    Parameters
    ----------
    log_dir : path or None
        PX4's log folder.
    flight_path : path or None
        The whole run's flight log.
    flight_utc_s : int
        The UTC start (s) of the flight log.
    """

    def __init__(self, log_dir, flight_path, flight_utc_s: int) -> None:
        self.log_dir = Path(log_dir) if log_dir is not None else None
        self.flight_path = Path(flight_path) if flight_path is not None else None
        self.flight_utc_s = int(flight_utc_s)

    def entries(self, known: dict[str, int]) -> list[LogEntry]:
        """Every log, oldest first; ``known``: name -> UTC start (s) of the logs this process wrote."""
        found: list[tuple[int, str, int]] = []
        root = self.log_dir
        if root is not None and root.is_dir():
            for p in sorted(root.glob("*/*.ulg")):
                name = f"{p.parent.name}/{p.name}"
                utc = known.get(name) or _utc_of_name(name) or int(p.stat().st_mtime)
                found.append((utc, name, p.stat().st_size))
        ff = self.flight_path
        if ff is not None and ff.is_file():
            found.append((known.get(ff.name, self.flight_utc_s), ff.name, ff.stat().st_size))
        return [LogEntry(name, utc, size) for utc, name, size in sorted(found)]

    def path(self, name: str, known: dict[str, int]) -> Path:
        """The file of a listed log; :class:`LogError` for any other name."""
        for e in self.entries(known):
            if e.name == name:
                if self.flight_path is not None and name == self.flight_path.name:
                    return self.flight_path
                return self.log_dir / name
        raise LogError(f"no log {name!r}")

    def read(self, name: str, offset: int, count: int, known: dict[str, int]) -> bytes:
        """Up to ``count`` (at most :data:`MAX_READ`) bytes of log ``name`` from ``offset``; b"" past its end."""
        if offset < 0 or not 0 <= count <= MAX_READ:
            raise LogError(f"bad range: offset {offset}, count {count} (at most {MAX_READ})")
        fd = os.open(self.path(name, known), os.O_RDONLY)
        try:
            return os.pread(fd, count, offset)
        finally:
            os.close(fd)

    def erase(self, open_paths: set, known: dict[str, int]) -> int:
        """Remove every log of the folder but the ``open_paths`` (and the emptied day folders); how many.
        Their names leave ``known``."""
        root = self.log_dir
        if root is None or not root.is_dir():
            return 0
        keep = {Path(p).resolve() for p in open_paths}
        n = 0
        for p in sorted(root.glob("*/*.ulg")):
            if p.resolve() not in keep:
                p.unlink()
                known.pop(f"{p.parent.name}/{p.name}", None)
                n += 1
        for d in root.iterdir():
            if d.is_dir() and not any(d.iterdir()):
                d.rmdir()
        return n
