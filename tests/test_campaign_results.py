"""sitl.campaign.results: parts written whole, read back one row per key, compacted, in plan order."""

from __future__ import annotations

import math
import os
import threading

import pyarrow.parquet as pq
import pytest

from sitl.campaign.results import ResultStore, StoreBusy, rows_to_table


def _row(key, v):
    return {"key": key, "case": int(key[1:]), "controller": "se3", "rms_w": v, "passed": v < 1, "reason": ""}


def test_append_read_dedup_compact_and_order(tmp_path):
    s = ResultStore(tmp_path)
    assert s.keys() == set() and s.read().num_rows == 0 and s.append([]) is None
    s.append([_row("k1", 0.1), _row("k2", math.nan)])
    s.append([_row("k3", 2.0), _row("k1", 9.9)])  # k1 again (two campaigns on one folder): the first wins
    assert [p.name.split("-")[1] for p in s.parts()] == ["000000", "000001"]
    assert not list(tmp_path.glob("rows/.*"))  # no temporary left behind
    assert s.keys() == {"k1", "k2", "k3"}
    t = s.read()
    assert t.num_rows == 3 and t.column("rms_w").to_pylist()[0] == 0.1
    assert t.schema.field("rms_w").type == "double" and t.schema.field("case").type == "int64"
    s.compact()
    assert len(s.parts()) == 1 and s.keys() == {"k1", "k2", "k3"}
    path = s.write_table(["k3", "k1", "k9"])  # plan order; k9 not flown yet
    assert pq.read_table(path).column("key").to_pylist() == ["k3", "k1"]


def test_all_nan_column_stays_float():
    t = rows_to_table([{"x": math.nan, "ok": True, "n": 1}, {"x": math.nan, "ok": False, "n": 2}])
    assert str(t.schema.field("x").type) == "double" and str(t.schema.field("ok").type) == "bool"


def test_two_writers_on_one_folder_lose_no_row(tmp_path):
    """Two stores appending at once (two campaigns, or a campaign and a test, on one folder): no part
    replaces another, every row is read back."""
    go = threading.Barrier(2)

    def write(tag):
        s = ResultStore(tmp_path)
        go.wait()
        for i in range(40):
            s.append([_row(f"{tag}{i}", 0.1), _row(f"{tag}{i + 1000}", 0.2)])

    threads = [threading.Thread(target=write, args=(tag,)) for tag in "ab"]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(ResultStore(tmp_path).keys()) == 160 and len(ResultStore(tmp_path).parts()) == 80


def test_the_lock_refuses_a_second_writer_until_the_first_is_done(tmp_path):
    first, second = ResultStore(tmp_path), ResultStore(tmp_path)
    with first.lock():
        with pytest.raises(StoreBusy, match=rf"another campaign \(pid {os.getpid()}\)"):
            with second.lock():
                pass
    with second.lock():  # released
        pass
