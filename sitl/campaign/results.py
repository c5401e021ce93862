"""The campaign's rows on disk: Parquet parts written as flights finish, one table at the end.

``OUT/rows/part-NNNNNN-TOKEN.parquet`` are batches of rows, each written to
a temporary name and renamed, so a part is whole or absent: a campaign killed
at any moment loses only the rows it had not yet written. ``TOKEN`` is the
writer's own (pid and random), so no part ever replaces another, whoever
writes. Reading takes every part and keeps the first row of each ``key``.
:meth:`ResultStore.compact` replaces the parts by one. ``OUT/results.parquet``
is the campaign's table: its planned rows, in plan order (case, then
controller). :meth:`ResultStore.lock` makes one campaign the folder's only
writer: a second one is refused with the first one's pid (:class:`StoreBusy`)
instead of interleaving its parts, its ``--fresh`` or its compaction.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import secrets
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

__all__ = ["ResultStore", "StoreBusy", "rows_to_table", "table_columns", "VOLATILE"]

VOLATILE = ("wall_s", "worker")  # differ from run to run; every other column is a function of the key


def rows_to_table(rows: list[dict]) -> pa.Table:
    """A table of ``rows`` (dicts with the same keys; floats stay float64, even when all NaN)."""
    if not rows:
        return pa.table({})
    cols = {}
    for k in rows[0]:
        vals = [r[k] for r in rows]
        if all(isinstance(v, bool) for v in vals):
            cols[k] = pa.array(vals, pa.bool_())
        elif all(isinstance(v, int) and not isinstance(v, bool) for v in vals):
            cols[k] = pa.array(vals, pa.int64())
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
            cols[k] = pa.array([float(v) for v in vals], pa.float64())
        else:
            cols[k] = pa.array([str(v) for v in vals], pa.string())
    return pa.table(cols)


def table_columns(table: pa.Table) -> dict:
    """``{column: numpy array}`` of a table (strings as object arrays)."""
    return {c: table.column(c).to_numpy(zero_copy_only=False) for c in table.column_names}


class StoreBusy(RuntimeError):
    """Another process holds the campaign folder's lock."""


class ResultStore:
    """Rows of one campaign folder ``out``."""

    def __init__(self, out: str | Path) -> None:
        self.out = Path(out)
        self.rows_dir = self.out / "rows"
        self._token = f"{os.getpid()}{secrets.token_hex(3)}"

    @contextlib.contextmanager
    def lock(self):
        """Hold ``OUT/.lock`` (``flock``, released even by a SIGKILL); :class:`StoreBusy` if another process has it."""
        self.out.mkdir(parents=True, exist_ok=True)
        f = open(self.out / ".lock", "a+")
        try:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                f.seek(0)
                holder = f.read().strip() or "?"
                raise StoreBusy(f"{self.out} is being written by another campaign (pid {holder}); "
                                "wait for it, or give this one another --out") from None
            f.seek(0)
            f.truncate()
            f.write(f"{os.getpid()}\n")
            f.flush()
            yield self
        finally:
            f.close()  # closing releases the lock

    def parts(self) -> list[Path]:
        return sorted(self.rows_dir.glob("part-*.parquet")) if self.rows_dir.is_dir() else []

    def _new_part(self) -> Path:
        """A part name after every present one, this writer's own (never an existing file's)."""
        parts = self.parts()
        index = int(parts[-1].stem.split("-")[1]) + 1 if parts else 0
        return self.rows_dir / f"part-{index:06d}-{self._token}.parquet"

    def _write(self, table: pa.Table) -> Path:
        self.rows_dir.mkdir(parents=True, exist_ok=True)
        path = self._new_part()
        tmp = path.with_name(f".{path.name}.tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, path)
        return path

    def append(self, rows: list[dict]) -> Path | None:
        """Write ``rows`` as one new part (atomically); returns its path."""
        if not rows:
            return None
        return self._write(rows_to_table(rows))

    def read(self) -> pa.Table:
        """Every row written so far, one per key (the first)."""
        tables = [pq.read_table(p) for p in self.parts()]
        if not tables:
            return pa.table({})
        t = pa.concat_tables(tables, promote_options="default")
        keys = t.column("key").to_pylist()
        seen: set = set()
        first = [i for i, k in enumerate(keys) if not (k in seen or seen.add(k))]
        return t.take(first) if len(first) != len(keys) else t

    def keys(self) -> set[str]:
        """Keys of the rows written so far."""
        keys: set = set()
        for p in self.parts():
            keys.update(pq.read_table(p, columns=["key"]).column("key").to_pylist())
        return keys

    def compact(self) -> None:
        """Replace the parts by one holding the same rows."""
        parts = self.parts()
        if len(parts) <= 1:
            return
        self._write(self.read())
        for p in parts:
            p.unlink()

    def table(self, keys: list[str]) -> pa.Table:
        """The rows of ``keys``, in that order (the ones written so far)."""
        t = self.read()
        if t.num_rows == 0:
            return t
        index = {k: i for i, k in enumerate(t.column("key").to_pylist())}
        return t.take([index[k] for k in keys if k in index])

    def write_table(self, keys: list[str]) -> Path:
        """``OUT/results.parquet``: :meth:`table` of ``keys``."""
        path = self.out / "results.parquet"
        tmp = path.with_name(f".results.{os.getpid()}.tmp")
        pq.write_table(self.table(keys), tmp)
        os.replace(tmp, path)
        return path
