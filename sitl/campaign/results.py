"""The campaign's rows on disk: Parquet parts written as flights finish, one table at the end.

``OUT/rows/part-NNNNNN.parquet`` are batches of rows, each written to a
temporary name and renamed, so a part is whole or absent: a campaign killed
at any moment loses only the rows it had not yet written. Reading takes every
part and keeps the first row of each ``key`` (a row is never written twice by
one campaign; two campaigns on one folder could). :meth:`ResultStore.compact`
replaces the parts by one. ``OUT/results.parquet`` is the campaign's table:
its planned rows, in plan order (case, then controller).
"""

from __future__ import annotations

import os
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

__all__ = ["ResultStore", "rows_to_table", "table_columns", "VOLATILE"]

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


class ResultStore:
    """Rows of one campaign folder ``out``."""

    def __init__(self, out: str | Path) -> None:
        self.out = Path(out)
        self.rows_dir = self.out / "rows"

    def parts(self) -> list[Path]:
        return sorted(self.rows_dir.glob("part-*.parquet")) if self.rows_dir.is_dir() else []

    def _next_index(self) -> int:
        parts = self.parts()
        return int(parts[-1].stem.split("-")[1]) + 1 if parts else 0

    def append(self, rows: list[dict]) -> Path | None:
        """Write ``rows`` as one new part (atomically); returns its path."""
        if not rows:
            return None
        self.rows_dir.mkdir(parents=True, exist_ok=True)
        path = self.rows_dir / f"part-{self._next_index():06d}.parquet"
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        pq.write_table(rows_to_table(rows), tmp)
        os.replace(tmp, path)
        return path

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
        t = self.read()
        path = self.rows_dir / f"part-{self._next_index():06d}.parquet"
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        pq.write_table(t, tmp)
        os.replace(tmp, path)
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
