"""Real processes for the campaign tests: the ``vtol-sitl campaign`` command, a ``dask scheduler``
with ``dask worker`` processes on 127.0.0.1 (free ports), and tables compared row for row."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from controller.transport.ports import free_tcp_port
from sitl.runtime.process import child_env

ROOT = Path(__file__).resolve().parents[1]
QUICK = ROOT / "campaigns" / "quick.toml"
VOLATILE = ("wall_s", "worker")


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def campaign(*args, sigint_ignored: bool = False, **kw) -> subprocess.Popen:
    """``python -m sitl.cli campaign ARGS`` in its own session (its own process group), output to pipes;
    ``sigint_ignored``: started as a shell starts ``cmd &`` (SIGINT ignored)."""
    return subprocess.Popen([sys.executable, "-m", "sitl.cli", "campaign", *map(str, args)], env=child_env(), cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=_ignore_sigint if sigint_ignored else None, **kw)


def run_campaign_cli(*args, timeout: float = 800) -> subprocess.CompletedProcess:
    """``vtol-sitl campaign ARGS`` to its end (killed with its session after ``timeout`` s)."""
    p = campaign(*args)
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        stop_session(p)
        raise
    return subprocess.CompletedProcess(p.args, p.returncode, out, err)


def session_pids(sid: int) -> list[int]:
    """Processes of session ``sid`` still alive (the campaign's own and its workers)."""
    pids = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = Path(f"/proc/{d}/stat").read_text()
            except OSError:
                continue
            fields = stat[stat.rindex(")") + 2:].split()
            if int(fields[3]) == sid and fields[0] != "Z":
                pids.append(int(d))
    return pids


def stop_session(p: subprocess.Popen, wait: float = 60.0) -> list[int]:
    """Wait up to ``wait`` s for every process of ``p``'s session to end, then SIGKILL the ones left
    (each by its pid; they were all started by this test); returns the pids that had to be killed."""
    deadline = time.monotonic() + wait
    while time.monotonic() < deadline:
        if p.poll() is not None and not session_pids(p.pid):
            return []
        time.sleep(0.1)
    left = session_pids(p.pid)
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    if p.poll() is None:
        p.wait(5)
    return left


def wait_for_rows(out: Path, n_parts: int = 1, timeout: float = 600.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if len(list((out / "rows").glob("part-*.parquet"))) >= n_parts:
            return
        time.sleep(0.05)
    raise AssertionError(f"no rows in {out} after {timeout} s")


def rows(path: Path) -> list[tuple]:
    """The table's rows without the volatile columns, NaN as None (so equal tables compare equal)."""
    t = pq.read_table(path)
    cols = [c for c in t.column_names if c not in VOLATILE]
    data = [t.column(c).to_pylist() for c in cols]
    fix = [[None if isinstance(v, float) and math.isnan(v) else v for v in col] for col in data]
    return list(zip(*fix))


class DaskCluster:
    """``dask scheduler`` + ``n`` ``dask worker --no-nanny`` processes on 127.0.0.1 (free ports)."""

    def __init__(self, n_workers: int = 2, log_dir: Path | None = None) -> None:
        self.port = free_tcp_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.n = n_workers
        self.log_dir = log_dir
        self.scheduler: subprocess.Popen | None = None
        self.workers: list[subprocess.Popen] = []

    def _start(self, argv, name):
        log = open(self.log_dir / f"{name}.log", "wb") if self.log_dir else subprocess.DEVNULL
        return subprocess.Popen([sys.executable, "-m", *argv], env=child_env(), cwd=ROOT, stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True)

    def start(self) -> "DaskCluster":
        http = ["--no-dashboard", "--dashboard-address", "127.0.0.1:0"]  # its HTTP endpoint on loopback too
        self.scheduler = self._start(["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port",
                                      str(self.port), *http], "scheduler")
        for i in range(self.n):
            self.workers.append(self._start(
                ["distributed.cli.dask_worker", self.address, "--nthreads", "1", "--no-nanny", "--host",
                 "127.0.0.1", *http, "--name", f"w{i}"], f"worker{i}"))
        from distributed import Client

        with Client(self.address, timeout="120s") as c:
            c.wait_for_workers(self.n, timeout=300)
        return self

    def stop(self) -> None:
        for p in self.workers + [self.scheduler]:
            if p is not None and p.poll() is None:
                p.terminate()
        for p in self.workers + [self.scheduler]:
            if p is not None:
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(5)

    def __enter__(self) -> "DaskCluster":
        try:
            return self.start()
        except BaseException:
            self.stop()
            raise

    def __exit__(self, *exc) -> None:
        self.stop()


_REFERENCE: dict = {}


def reference_rows() -> list[tuple]:
    """The quick spec's table flown once per test session on a 2-worker LocalCluster (cached)."""
    if "rows" not in _REFERENCE:
        import atexit
        import shutil
        import tempfile

        tmp = Path(tempfile.mkdtemp(prefix="campaign-reference-"))
        atexit.register(shutil.rmtree, tmp, True)
        r = run_campaign_cli(QUICK, "--out", tmp / "out", "--workers", "2", "--no-plots")
        assert r.returncode == 0, r.stderr
        _REFERENCE["rows"] = rows(tmp / "out" / "results.parquet")
    return _REFERENCE["rows"]


def synthetic(n=30, seed=0):
    """Two controllers on the same cases: the error grows with ``a`` and does not depend on ``b``."""
    rng = np.random.default_rng(seed)
    a, b = rng.random(n), rng.random(n)
    cols = {"controller": np.array(["c1"] * n + ["c2"] * n, dtype=object),
            "a": np.concatenate([a, a]), "b": np.concatenate([b, b])}
    e1 = 0.01 + 0.1 * a
    e2 = 0.02 + 0.3 * a ** 2
    e2[0] = math.nan  # one diverged flight
    cols["rms_w"] = np.concatenate([e1, e2])
    cols["passed"] = cols["rms_w"] <= 0.2
    cols["reason"] = np.array(["" if p else "rms x m > 0.2 m" for p in cols["passed"]], dtype=object)
    cols["reason"][n] = "diverged: ValueError: x"
    cols["max_err_w"] = cols["rms_w"] * 1.5
    cols["settle_time"] = np.full(2 * n, 3.0)
    return cols
