"""The full-rate record: one row per control period, kept in memory and written as Parquet (or CSV).

The simulator records the true state and the applied command of every
control period, the controller the reference it tracked, its mode and its
observer estimates (``--record PATH`` on each process). A
:class:`RecordWriter` keeps the rows as they come (one ``list.append`` on the
step path; the conversion to columns happens when rows are written) and
writes them

- as Parquet (the default, any suffix but ``.csv``; pyarrow, zstd, byte
  stream split floats): every ``spill_rows`` rows, on :meth:`RecordWriter.flush`
  (a :class:`~controller.transport.wire.FlushRequest`) and on close, the
  rows so far go to a part file ``<path>.part-NNNN``; closing merges the parts
  into ``<path>`` and removes them, so a record can be read mid-run (after a
  flush) and survives a killed process (its parts stay);
- as CSV (a path ending in ``.csv``): appended as they are written, each float
  as ``repr`` (the shortest string that reads back as the same number).

:func:`read_record` reads either, whole or from its parts, as columns of
numpy arrays (``int64`` for the integer columns, ``float64`` for the rest).
Floats are written exactly, so equal records have equal numbers.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np

__all__ = ["RecordWriter", "RecordError", "read_record", "record_format", "write_columns", "PART",
           "CONTROL_COLUMNS", "CONTROL_INTS", "status_row"]

PART = ".part-"  # a part file is <path>.part-NNNN
SPILL_ROWS = 16384  # rows kept in memory before they are written (about 33 s of simulated time at 500 Hz)


#: The controller's record (``python -m controller --record``): per step, what it flew and estimated.
#: ``ref_*`` the reference position (m, NED; the measured position in the idle modes), ``yaw_ref`` (rad),
#: ``eso_acc_*`` the ESO's compound translational disturbance (m/s^2, NED), ``eso_rot_*`` the rotational
#: one (rad/s^2, body).
CONTROL_COLUMNS = (
    ["seq", "t", "mode", "armed", "mission_id", "mission_current", "mission_reached"]
    + [f"ref_{a}" for a in "ned"] + ["yaw_ref"]
    + [f"eso_acc_{a}" for a in "ned"] + [f"eso_rot_{a}" for a in "xyz"]
)
CONTROL_INTS = frozenset(["seq", "mode", "armed", "mission_id", "mission_current", "mission_reached"])


def status_row(msg) -> tuple:
    """The :data:`CONTROL_COLUMNS` after ``seq, t`` of a :class:`~controller.transport.wire.StatusMsg`."""
    r, da, dr = msg.reference, msg.dist_accel_ned, msg.dist_rot
    return (int(msg.mode), int(bool(msg.armed)), msg.mission_id, msg.mission_current, msg.mission_reached,
            float(r[0]), float(r[1]), float(r[2]), float(r[15]),
            float(da[0]), float(da[1]), float(da[2]), float(dr[0]), float(dr[1]), float(dr[2]))


class RecordError(RuntimeError):
    """A record that is missing, empty or unreadable (one line for the user)."""


def record_format(path: str | os.PathLike) -> str:
    """``"csv"`` for a path ending in ``.csv``, else ``"parquet"``."""
    return "csv" if str(path).lower().endswith(".csv") else "parquet"


def _parquet():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:  # pragma: no cover - a dependency of the package
        raise RecordError("Parquet records need pyarrow (pip install pyarrow), or give a .csv path") from exc
    return pa, pq


def _table(columns: Sequence[str], ints: frozenset[str], data: dict[str, np.ndarray]):
    pa, _ = _parquet()
    arrays = [pa.array(np.asarray(data[c], dtype=np.int64 if c in ints else np.float64)) for c in columns]
    return pa.Table.from_arrays(arrays, names=list(columns))


def _write_parquet(table, path: Path) -> None:
    _, pq = _parquet()
    floats = [f.name for f in table.schema if str(f.type) == "double"]
    pq.write_table(table, path, compression="zstd", use_byte_stream_split=floats or False, use_dictionary=False)


def write_columns(data: dict[str, np.ndarray], path: str | os.PathLike, columns: Sequence[str],
                  ints: Iterable[str] = ()) -> Path:
    """Write ``data`` (columns of equal length) to ``path`` as Parquet or CSV (by its suffix)."""
    path = Path(path)
    ints = frozenset(ints)
    if record_format(path) == "csv":
        n = len(data[columns[0]]) if columns else 0
        with open(path, "w", encoding="ascii", newline="\n") as f:
            f.write(",".join(columns) + "\n")
            f.write(_csv_rows(columns, ints, data, n))
    else:
        _write_parquet(_table(columns, ints, data), path)
    return path


def _csv_rows(columns: Sequence[str], ints: frozenset[str], data: dict[str, np.ndarray], n: int) -> str:
    cols = [np.asarray(data[c]).tolist() for c in columns]
    kinds = [c in ints for c in columns]
    lines = []
    for k in range(n):
        lines.append(",".join(str(int(col[k])) if is_int else repr(float(col[k])) for col, is_int in zip(cols, kinds)))
    return "".join(line + "\n" for line in lines)


class RecordWriter:
    """Rows of one full-rate record (module docstring).

    Parameters
    ----------
    path : path
        Where the record goes: ``.csv`` for CSV, anything else Parquet.
    columns : sequence of str
        Column names, in order.
    expand : callable(item) -> sequence of numbers
        Turns what :meth:`append` was given into one row of ``len(columns)``
        values; called when rows are written, not on the step path.
    ints : iterable of str
        The columns stored as integers.
    spill_rows : int
        Rows kept in memory before they are written.
    """

    def __init__(self, path: str | os.PathLike, columns: Sequence[str], expand: Callable[[object], Sequence[float]],
                 ints: Iterable[str] = (), spill_rows: int = SPILL_ROWS) -> None:
        self.path = Path(path)
        self.columns = tuple(columns)
        self.ints = frozenset(ints)
        self.format = record_format(self.path)
        self._expand = expand
        self._spill_rows = max(1, int(spill_rows))
        self._items: list = []
        self._lock = threading.Lock()
        self._parts = 0
        self.rows = 0  # rows written so far
        self._closed = False
        if self.format == "parquet":
            _parquet()  # fail now, not at the first spill
            for old in self.path.parent.glob(self.path.name + PART + "*"):
                old.unlink()  # a previous run's parts would be read as this one's
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.format == "csv":
            with open(self.path, "w", encoding="ascii", newline="\n") as f:
                f.write(",".join(self.columns) + "\n")
        elif self.path.exists():
            self.path.unlink()

    def append(self, item) -> None:
        """Keep one row (as ``item``, expanded later); writes when ``spill_rows`` are kept."""
        with self._lock:
            self._items.append(item)
            if len(self._items) >= self._spill_rows:
                self._write_locked()

    def flush(self) -> int:
        """Write the rows kept so far (readable with :func:`read_record` from now on); the rows written in all."""
        with self._lock:
            self._write_locked()
            return self.rows

    def _write_locked(self) -> None:
        items, self._items = self._items, []
        if not items or self._closed:
            return
        rows = np.array([self._expand(it) for it in items], dtype=np.float64).reshape(len(items), len(self.columns))
        data = {c: rows[:, k] for k, c in enumerate(self.columns)}
        if self.format == "csv":
            with open(self.path, "a", encoding="ascii", newline="\n") as f:
                f.write(_csv_rows(self.columns, self.ints, data, len(items)))
        else:
            part = self.path.with_name(f"{self.path.name}{PART}{self._parts:04d}")
            tmp = part.with_name(part.name + ".tmp")
            _write_parquet(_table(self.columns, self.ints, data), tmp)
            os.replace(tmp, part)  # a reader never sees half a part
            self._parts += 1
        self.rows += len(items)

    def close(self) -> Path:
        """Write what is left; Parquet: merge the parts into ``path`` (and remove them). Returns ``path``."""
        with self._lock:
            if self._closed:
                return self.path
            self._write_locked()
            self._closed = True
            if self.format == "parquet":
                parts = _parts(self.path)
                if parts:
                    _, pq = _parquet()
                    import pyarrow as pa

                    table = pa.concat_tables([pq.read_table(p) for p in parts])
                else:
                    table = _table(self.columns, self.ints, {c: np.empty(0) for c in self.columns})
                tmp = self.path.with_name(self.path.name + ".tmp")
                _write_parquet(table, tmp)
                os.replace(tmp, self.path)
                for p in parts:
                    p.unlink()
        return self.path


def _parts(path: Path) -> list[Path]:
    return sorted(p for p in path.parent.glob(path.name + PART + "*") if not p.name.endswith(".tmp"))


def read_record(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The columns of a record (Parquet file, its parts mid-run, or CSV), in file order.

    Raises :class:`RecordError` when there is no such record.
    """
    path = Path(path)
    if record_format(path) == "csv":
        if not path.is_file():
            raise RecordError(f"no record at {path}")
        with open(path, encoding="ascii") as f:
            header = f.readline().strip().split(",")
        if header == [""]:
            raise RecordError(f"{path}: not a record (no header)")
        rows = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        if rows.size == 0:
            rows = np.empty((0, len(header)))
        return {name: rows[:, k] for k, name in enumerate(header)}
    _, pq = _parquet()
    if path.is_file():
        tables = [pq.read_table(path)]
    else:
        parts = _parts(path)
        if not parts:
            raise RecordError(f"no record at {path}")
        tables = [pq.read_table(p) for p in parts]
    out: dict[str, list] = {}
    for tb in tables:
        for name in tb.column_names:
            out.setdefault(name, []).append(tb.column(name).to_numpy())
    return {name: np.concatenate(chunks) for name, chunks in out.items()}
