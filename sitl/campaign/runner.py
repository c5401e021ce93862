"""Run a campaign's tasks on Dask (or in a plain loop) and stream the rows to the store.

:func:`run_campaign` skips the tasks whose key is already in the store
(resume), submits the rest, and writes rows as they finish
(``distributed.as_completed``), a Parquet part every ``batch`` rows or
``flush_seconds``, whichever comes first. A Ctrl-C (or SIGTERM) writes what has
finished and stops; a SIGKILL loses the flights in flight and the finished rows
of the last ``flush_seconds`` at most; rerunning resumes. A worker that dies
only costs its task, which the scheduler gives to another worker.

Executors:

- :func:`local_client`: a ``distributed.LocalCluster`` of ``n`` worker processes
  (one thread each) on 127.0.0.1, with this checkout on their ``PYTHONPATH``;
- :func:`remote_client`: an existing scheduler (``dask scheduler`` +
  ``dask worker`` processes, which must import this same code); an unreachable
  address raises :class:`SchedulerUnreachable` within ``timeout`` seconds;
- ``client=None``: a plain loop in this process (the baseline of the benchmark).
"""

from __future__ import annotations

import logging
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Callable, Iterable

from sitl.campaign.results import ResultStore
from sitl.campaign.task import failed_row, run_task

__all__ = ["SchedulerUnreachable", "local_client", "remote_client", "run_campaign", "iter_results",
           "worker_env", "RunStats"]


class SchedulerUnreachable(RuntimeError):
    """No Dask scheduler answered at the address in time."""


def worker_env() -> dict[str, str]:
    """Environment for worker processes: this checkout first on ``PYTHONPATH``, one thread per library."""
    root = str(Path(__file__).resolve().parents[2])
    old = os.environ.get("PYTHONPATH")
    env = {"PYTHONPATH": root + (os.pathsep + old if old else "")}
    for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        env[k] = "1"
    return env


def local_client(n_workers: int):
    """A ``distributed.Client`` on a new ``LocalCluster`` of ``n_workers`` processes on 127.0.0.1."""
    from distributed import Client, LocalCluster

    # The workers start with SIGINT ignored (inherited): a Ctrl-C reaches the whole process group, and
    # stopping is this process's job (it writes the finished rows, then closes the cluster).
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        cluster = LocalCluster(  # everything on 127.0.0.1, free ports (the scheduler's HTTP endpoint too)
            n_workers=n_workers, threads_per_worker=1, processes=True, host="127.0.0.1", scheduler_port=0,
            dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR, env=worker_env(),
        )
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)
    return Client(cluster)


def remote_client(address: str, timeout: float = 5.0):
    """A ``distributed.Client`` connected to the scheduler at ``address`` within ``timeout`` s."""
    from distributed import Client

    try:
        return Client(address, timeout=f"{timeout}s")
    except (OSError, TimeoutError) as e:
        raise SchedulerUnreachable(f"no Dask scheduler at {address} answered within {timeout:g} s ({e})") from None
    except ValueError as e:  # a malformed address
        raise SchedulerUnreachable(f"scheduler address {address!r}: {e}") from None


def iter_results(tasks: list[dict], client=None, dropped: set | None = None) -> Iterable[dict]:
    """Rows of ``tasks`` as they finish: on ``client`` (Dask) or in a plain loop when ``None``.

    ``dropped``: keys a caller adds to while iterating (e.g. a tuner's pruned trial); their tasks not
    yet finished are cancelled (not flown, or their row not yielded).
    """
    dropped = set() if dropped is None else dropped
    if client is None:
        for t in tasks:
            if t["key"] not in dropped:
                yield run_task(t)
        return
    from distributed import as_completed

    futures = [client.submit(run_task, t, key=f"flight-{t['key']}", pure=False) for t in tasks]
    task_of = {f.key: t for f, t in zip(futures, tasks)}
    live = {t["key"]: f for f, t in zip(futures, tasks)}
    try:
        for fut in as_completed(futures):
            key = task_of[fut.key]["key"]
            live.pop(key, None)
            if key in dropped:
                fut.release()
                continue
            try:
                row = fut.result()
            except Exception as e:  # noqa: BLE001 - e.g. KilledWorker: the task took down every worker it met
                row = failed_row(task_of[fut.key], f"error: {type(e).__name__}: {e}")
            yield row
            fut.release()
            gone = [live.pop(k) for k in list(live) if k in dropped]
            if gone:
                client.cancel(gone)
    finally:
        client.cancel([f for f in futures if not f.done()])


class RunStats:
    """Counts and timing of one run (for the progress line and the summary)."""

    def __init__(self, planned: int, skipped: int) -> None:
        self.planned, self.skipped, self.done, self.failed = planned, skipped, 0, 0
        self.t0 = time.perf_counter()

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def line(self, width: int = 24) -> str:
        """``[#######.........]  120/400  2.1 flights/s, 3 failed, 57 s elapsed, ETA 2 min 13 s``."""
        todo = self.planned - self.skipped
        have = self.skipped + self.done
        rate = self.done / self.elapsed if self.elapsed > 0 else 0.0
        eta = (todo - self.done) / rate if rate > 0 else float("nan")
        fill = int(round(width * have / self.planned)) if self.planned else width
        eta_s = "?" if eta != eta else (f"{int(eta // 60)} min {int(eta % 60):02d} s" if eta >= 60 else f"{eta:.0f} s")
        return (f"[{'#' * fill}{'.' * (width - fill)}] {have:5d}/{self.planned}  {rate:5.2f} flights/s, "
                f"{self.failed} failed, {self.elapsed:.0f} s elapsed, ETA {eta_s}")


def run_campaign(tasks: list[dict], store: ResultStore, client=None, *, batch: int = 16, flush_seconds: float = 2.0,
                 progress: Callable[[str], None] | None = None,
                 on_row: Callable[[dict], Iterable[str]] | None = None) -> RunStats:
    """Fly the tasks whose key is not yet in ``store``; returns the counts.

    ``on_row(row)``, called on every row as it comes, returns the keys of
    tasks no longer wanted (they are cancelled; a tuner prunes a trial so).
    ``KeyboardInterrupt`` (Ctrl-C, or SIGTERM turned into it by the caller) is
    re-raised after the rows already finished are written.
    """
    have = store.keys()
    todo = [t for t in tasks if t["key"] not in have]
    stats = RunStats(len(tasks), len(tasks) - len(todo))
    say = progress or (lambda s: print(s, file=sys.stderr, flush=True))
    buf: list[dict] = []
    last = time.monotonic()
    said = 0
    dropped: set = set()
    try:
        for row in iter_results(todo, client, dropped):
            buf.append(row)
            stats.done += 1
            stats.failed += not row["passed"]
            if on_row is not None:
                dropped.update(on_row(row) or ())
            if len(buf) >= batch or time.monotonic() - last >= flush_seconds:
                store.append(buf)
                buf = []
                last = time.monotonic()
                said = stats.done
                say(stats.line())
    finally:
        store.append(buf)  # also on Ctrl-C: what finished is kept
    if stats.done != said:
        say(stats.line())
    return stats
