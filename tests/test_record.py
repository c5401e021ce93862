"""controller.transport.record: the full-rate record as Parquet parts merged on close, or CSV, read back exactly."""

from __future__ import annotations

import numpy as np
import pytest

from controller.transport.record import PART, RecordError, RecordWriter, read_record
from sitl.runtime.recorder import RECORD_HEADER, Recorder, csv_row

COLUMNS = ["seq", "t", "a", "b"]


def _rows(n):
    rng = np.random.default_rng(3)
    return [(k, k * 0.002, *rng.normal(size=2).tolist()) for k in range(n)]


def test_parquet_parts_readable_mid_run_and_merged_on_close(tmp_path):
    path = tmp_path / "r.parquet"
    w = RecordWriter(path, COLUMNS, lambda r: r, ints=("seq",), spill_rows=100)
    rows = _rows(250)
    for r in rows[:230]:
        w.append(r)
    assert len(list(tmp_path.glob("r.parquet" + PART + "*"))) == 2  # spilled at 100 and 200 rows
    assert w.flush() == 230  # the 30 kept rows become a third part
    mid = read_record(path)  # not closed: read from the parts
    assert list(mid) == COLUMNS and len(mid["t"]) == 230 and mid["seq"].dtype == np.int64
    for r in rows[230:]:
        w.append(r)
    assert w.close() == path
    assert not list(tmp_path.glob("*" + PART + "*"))  # merged into one file
    back = read_record(path)
    assert np.array_equal(back["seq"], np.arange(250))
    for k, name in enumerate(COLUMNS[1:], start=1):
        assert np.array_equal(back[name], np.array([r[k] for r in rows])), name  # exact floats


def test_csv_is_the_simulators_old_format_byte_for_byte(tmp_path):
    rng = np.random.default_rng(1)
    items = [(k, k * 0.002, rng.normal(size=16), float(rng.normal()), tuple(rng.normal(size=3).tolist()))
             for k in range(50)]
    rec = Recorder(tmp_path / "sim.csv", spill_rows=7)
    for seq, t, x, thrust, torque in items:
        rec(seq, t, x, False, thrust, torque)
    rec.close()
    expected = RECORD_HEADER + "".join(csv_row(s, t, x.tolist(), T, tq) for s, t, x, T, tq in items)
    assert (tmp_path / "sim.csv").read_text() == expected
    back = read_record(tmp_path / "sim.csv")
    assert np.array_equal(back["x3"], np.array([it[2][3] for it in items]))


def test_a_previous_runs_parts_are_not_read_as_this_ones(tmp_path):
    path = tmp_path / "r.parquet"
    old = RecordWriter(path, COLUMNS, lambda r: r, ints=("seq",), spill_rows=10)
    for r in _rows(25):
        old.append(r)  # two parts left behind (a killed process)
    RecordWriter(path, COLUMNS, lambda r: r, ints=("seq",))
    with pytest.raises(RecordError, match="no record"):
        read_record(path)


def test_missing_record_is_one_line(tmp_path):
    with pytest.raises(RecordError, match="no record at"):
        read_record(tmp_path / "none.parquet")
    with pytest.raises(RecordError, match="no record at"):
        read_record(tmp_path / "none.csv")
