"""sitl.tune.driver on real Dask: a study killed halfway (SIGINT, then SIGKILL) and resumed is the same
study, no trial lost or told twice, no flight flown twice; a ``dask scheduler`` with two ``dask worker``
processes gives the same trials as a LocalCluster for the same sampler seed."""

from __future__ import annotations

import collections
import signal

import pyarrow.parquet as pq
import pytest

from tests.campaign_harness import DaskCluster, stop_session
from tests.tune_harness import run_tune, tiny_spec, trials, tune, wait_for_line

pytestmark = [pytest.mark.timeout(900), pytest.mark.slow]  # whole studies on real clusters: minutes when loaded

_REF: dict = {}


def reference(tmp_path_factory) -> list[tuple]:
    """The tiny study run once, uninterrupted, on a 2-worker LocalCluster."""
    if "trials" not in _REF:
        d = tmp_path_factory.mktemp("tune-reference")
        r = run_tune(tiny_spec(d), "--workers", "2", "--output", d / "out", "--no-plots")
        assert r.returncode == 0, r.stderr
        _REF["trials"] = trials(d / "out")
        _REF["out"] = d / "out"
    return _REF["trials"]


def _stored_keys(out) -> list[str]:
    keys = []
    for p in sorted((out / "rows").glob("part-*.parquet")):
        keys += pq.read_table(p, columns=["key"]).column("key").to_pylist()
    return keys


def test_killed_halfway_and_resumed_is_the_same_study(tmp_path, tmp_path_factory):
    ref = reference(tmp_path_factory)
    assert [t[0] for t in ref] == list(range(8))  # numbers 0..7, each once
    spec, out = tiny_spec(tmp_path), tmp_path / "out"
    seen: list[str] = []
    p = tune(spec, "--workers", "2", "--output", out, "--no-plots")
    try:
        wait_for_line(p, "trial   1:", seen)  # the first batch told
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=300)
    finally:
        stop_session(p)
    assert p.returncode == 130, err
    assert "tune: interrupted:" in err and "--resume" in err

    r = run_tune(spec, "--workers", "2", "--output", out, "--no-plots")  # no --resume: refused, nothing run
    assert r.returncode == 2 and "--resume" in r.stderr

    p = tune(spec, "--workers", "2", "--output", out, "--no-plots", "--resume")
    try:
        wait_for_line(p, "trial   3:", seen)
        p.send_signal(signal.SIGKILL)
        p.wait(60)
    finally:
        left = stop_session(p)  # the local cluster's workers end with the tuner
    assert p.returncode == -signal.SIGKILL and left == []
    keys = _stored_keys(out)
    assert keys and len(keys) == len(set(keys))  # no flight stored twice across the stops

    r = run_tune(spec, "--workers", "2", "--output", out, "--no-plots", "--resume")
    assert r.returncode == 0, r.stderr
    got = trials(out)
    assert got == ref  # the same trials: numbers, states, parameters, objectives, the rows' keys
    told = collections.Counter(line.split(":")[0] for line in seen + r.stdout.splitlines()
                               if line.startswith("trial "))
    assert all(v == 1 for v in told.values()), told  # none told twice
    keys_of = pq.read_table(out / "trials.parquet").column("keys").to_pylist()
    every = {k for ks in keys_of for k in ks.split(",") if k}
    assert every and every <= set(_stored_keys(out))  # every trial's rows are in the store


def test_scheduler_and_two_workers_give_the_same_trials(tmp_path, tmp_path_factory):
    ref = reference(tmp_path_factory)
    with DaskCluster(2, tmp_path) as cluster:
        r = run_tune(tiny_spec(tmp_path), "--scheduler", cluster.address, "--output", tmp_path / "out", "--no-plots")
        assert r.returncode == 0, r.stderr
        assert f"on Dask at {cluster.address} (2 workers)" in r.stdout
    assert trials(tmp_path / "out") == ref
