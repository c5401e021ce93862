"""sitl.campaign.runner on real Dask: a LocalCluster, a ``dask scheduler`` with two ``dask worker``
processes and a plain loop give the same table row for row; a worker SIGKILLed mid-run costs only
its task; an unreachable scheduler is one line within 10 s."""

from __future__ import annotations

import os
import signal
import time

import pyarrow.parquet as pq
import pytest

from controller.transport.ports import free_tcp_port
from tests.campaign_harness import QUICK, DaskCluster, reference_rows, rows, run_campaign_cli, \
    campaign, stop_session, wait_for_rows

pytestmark = pytest.mark.timeout(900)  # minutes on a loaded 2-core machine; seconds on an idle one
N_CONTROLLERS = 4


def test_local_cluster_table_is_complete_and_paired():
    ref = reference_rows()
    assert len(ref) == 40 * N_CONTROLLERS and len({r[0] for r in ref}) == 40 * N_CONTROLLERS
    assert [r[2] for r in ref] == [i for i in range(40) for _ in range(N_CONTROLLERS)]  # plan order
    assert len({r[1] for r in ref}) == 40  # one case key per case, shared by its controllers


def test_dask_scheduler_and_worker_processes_give_the_same_table(tmp_path):
    with DaskCluster(2, tmp_path) as cluster:
        r = run_campaign_cli(QUICK, "--out", tmp_path / "out", "--scheduler", cluster.address, "--no-plots")
        assert r.returncode == 0, r.stderr
        assert f"on Dask at {cluster.address} (2 workers)" in r.stdout
    assert rows(tmp_path / "out" / "results.parquet") == reference_rows()


@pytest.mark.parametrize("where", [["--serial"], ["--workers", "1"]], ids=["plain-loop", "one-worker"])
def test_fewer_workers_same_rows(tmp_path, where):
    r = run_campaign_cli(QUICK, "--out", tmp_path / "out", "--cases", "5", "--no-plots", *where)
    assert r.returncode == 0, r.stderr
    assert rows(tmp_path / "out" / "results.parquet") == reference_rows()[:5 * N_CONTROLLERS]


def test_killed_worker_only_reruns_its_task(tmp_path):
    from distributed import Client

    n = 12
    with DaskCluster(2, tmp_path) as cluster, Client(cluster.address) as watch:
        addr = {w["name"]: a for a, w in watch.scheduler_info()["workers"].items()}
        p = campaign(QUICK, "--out", tmp_path / "out", "--scheduler", cluster.address, "--cases", n, "--no-plots")
        try:
            wait_for_rows(tmp_path / "out")  # flights are running on both workers
            deadline = time.monotonic() + 30
            while len(watch.processing()[addr["w0"]]) < 2 and time.monotonic() < deadline:
                time.sleep(0.005)  # one flight running on w0 and the next one given to it
            in_flight = [k.removeprefix("flight-") for k in watch.processing()[addr["w0"]]]
            os.kill(cluster.workers[0].pid, signal.SIGKILL)
            out, err = p.communicate(timeout=600)
        finally:
            stop_session(p)
        assert cluster.workers[0].wait(5) == -signal.SIGKILL
    assert p.returncode == 0, err
    got = rows(tmp_path / "out" / "results.parquet")
    assert got == reference_rows()[:n * N_CONTROLLERS]  # complete, one row per task, same numbers
    t = pq.read_table(tmp_path / "out" / "results.parquet")
    worker_of = dict(zip(t.column("key").to_pylist(), t.column("worker").to_pylist()))
    assert len(in_flight) == 2 and all(k in worker_of for k in in_flight)
    survivor = f":{cluster.workers[1].pid}"
    assert any(worker_of[k].endswith(survivor) for k in in_flight)  # the killed worker's tasks, flown by the other


def test_unreachable_scheduler_is_one_line_within_10_s(tmp_path):
    address = f"tcp://127.0.0.1:{free_tcp_port()}"  # nothing listens there
    t0 = time.monotonic()  # the same command failing right after reading the spec: start-up time on this machine
    assert run_campaign_cli(QUICK, "--out", tmp_path / "o", "--cases", "999", timeout=120).returncode == 2
    startup = time.monotonic() - t0
    t0 = time.monotonic()
    r = run_campaign_cli(QUICK, "--out", tmp_path / "out", "--scheduler", address, timeout=120)  # default: 5 s
    took = time.monotonic() - t0
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"campaign: no Dask scheduler at {address} answered within 5 s")
    assert took - startup < 10, (took, startup)  # the error within 10 s of the start of the run
    assert not (tmp_path / "out" / "rows").exists()
