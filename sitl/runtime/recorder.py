"""The simulator's full-rate record: every control period's published state and applied command.

Parquet, or CSV for a ``.csv`` path (:class:`controller.transport.record.RecordWriter`);
columns :data:`RECORD_COLUMNS`. :func:`write_flightlog_csv` writes the same CSV
from an in-process flight (:class:`sitl.runtime.inprocess.FlightLog`), so the
two runs compare file to file.
"""

from __future__ import annotations

from pathlib import Path

from controller.transport.record import RecordWriter

__all__ = ["RECORD_COLUMNS", "RECORD_HEADER", "Recorder", "csv_row", "write_flightlog_csv"]

RECORD_COLUMNS = (["seq", "t"] + [f"x{i}" for i in range(16)]
                  + ["thrust_d", "torque_d_x", "torque_d_y", "torque_d_z"])
RECORD_HEADER = ",".join(RECORD_COLUMNS) + "\n"


def csv_row(seq, t, x, thrust, torque) -> str:
    """One CSV row of the record (exact floats)."""
    # repr() is the shortest string that reads back as the same float: equal files <=> equal numbers
    return (f"{int(seq)},{float(t)!r}," + ",".join(map(repr, x))
            + f",{float(thrust)!r},{float(torque[0])!r},{float(torque[1])!r},{float(torque[2])!r}\n")


def _expand(item) -> list[float]:
    seq, t, x, thrust, torque = item
    return [seq, t, *x.tolist(), thrust, *torque]


class Recorder:
    """Every control period: the published state and the applied command (exact floats), Parquet or CSV.

    Rows are kept as they come and written by :class:`controller.transport.record.RecordWriter`
    (columns :data:`RECORD_COLUMNS`; a ``.csv`` path gives CSV with
    :data:`RECORD_HEADER`, anything else Parquet).
    """

    def __init__(self, path: str | Path, spill_rows: int | None = None) -> None:
        self.path = Path(path)
        kw = {} if spill_rows is None else {"spill_rows": spill_rows}
        self.writer = RecordWriter(self.path, RECORD_COLUMNS, _expand, ints=("seq",), **kw)
        self._append = self.writer.append

    def __call__(self, seq, t, x, on_ground, thrust, torque) -> None:
        self._append((seq, t, x, thrust, torque))

    def flush(self) -> int:
        """Write the rows so far; the rows written in all."""
        return self.writer.flush()

    def close(self) -> None:
        self.writer.close()


def write_flightlog_csv(flight_log, path: str | Path) -> None:
    """The same CSV as :class:`Recorder`, from a :class:`sitl.runtime.inprocess.FlightLog`."""
    with open(path, "w", encoding="ascii", newline="\n") as f:
        f.write(RECORD_HEADER)
        for k in range(flight_log.t.shape[0]):
            f.write(csv_row(k, float(flight_log.t[k]), flight_log.x[k].tolist(), float(flight_log.thrust_d[k]),
                         flight_log.torque_d[k].tolist()))
