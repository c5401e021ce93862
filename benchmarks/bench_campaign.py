"""Campaign throughput in ONE run: a plain loop vs Dask with 1 worker vs Dask with 2 workers.

    PYTHONPATH=. python benchmarks/bench_campaign.py [--spec campaigns/paper-envelope.toml] [--cases 25] [--chunks 5]

The same flights (the first ``--cases`` cases of the spec, every controller:
``--cases x controllers`` flights of the spec's duration) are flown three ways,
each through :func:`sitl.campaign.runner.iter_results` (the code the campaign
runs, rows not written), interleaved in ``--chunks`` chunks (each chunk flown
the three ways, in a rotating order) so a change of machine load hits all
three alike:

1. a plain loop in this process (``client=None``);
2. a ``LocalCluster`` of 1 worker process;
3. a ``LocalCluster`` of 2 worker processes.

Every worker (and this process) first flies one short flight of each controller,
untimed, so compiling or loading the numba kernels is not measured; cluster
start-up is not measured either. Prints flights/s of each, the speed-up of 2
workers over 1, the Dask overhead of 1 worker against the plain loop, and the
load average before and after (read the figures with it: other processes on
a 2-core machine take CPU from the flights).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sitl.campaign.runner import iter_results, local_client  # noqa: E402
from sitl.campaign.spec import load_spec  # noqa: E402
from sitl.campaign.task import make_tasks, run_task  # noqa: E402


def _warm(tasks: list[dict]) -> None:
    """One 0.1 s flight of each controller (loads the compiled kernels)."""
    for t in tasks:
        run_task(dict(t, duration=0.1, window=0.0))


def _timed(tasks: list[dict], client) -> float:
    t0 = time.perf_counter()
    n = sum(1 for _ in iter_results(tasks, client))
    assert n == len(tasks)
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--spec", default=str(Path(__file__).resolve().parents[1] / "campaigns" / "paper-envelope.toml"))
    p.add_argument("--cases", type=int, default=25, help="first N cases of the spec (default 25)")
    p.add_argument("--chunks", type=int, default=5, help="interleave the three ways in this many chunks (default 5)")
    args = p.parse_args(argv)
    spec = load_spec(args.spec)
    tasks = make_tasks(spec, args.cases)
    warm = [t for t in tasks if t["case"] == 0]
    load0 = os.getloadavg()
    print(f"{spec.name}: {args.cases} cases x {len(spec.controllers)} controllers = {len(tasks)} flights of "
          f"{spec.duration:g} s, in {args.chunks} chunks; {os.cpu_count()} cores; "
          f"load average {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}", flush=True)
    _warm(warm)
    clients = {n: local_client(n) for n in (1, 2)}
    logging.getLogger("distributed").setLevel(logging.ERROR)  # no INFO lines when the clusters close
    ways = ["loop", 1, 2]
    wall = {w: 0.0 for w in ways}
    ratios = []
    try:
        for c in clients.values():
            c.run(_warm, warm)
        size = -(-args.cases // args.chunks)
        for k in range(args.chunks):
            chunk = [t for t in tasks if k * size <= t["case"] < (k + 1) * size]
            if not chunk:
                break
            got = {}
            for w in ways[k % 3:] + ways[:k % 3]:  # a different order in each chunk
                got[w] = _timed(chunk, None if w == "loop" else clients[w])
                wall[w] += got[w]
            ratios.append((got[1] / got[2], got[1] / got["loop"] - 1))
            print(f"chunk {k + 1}: {len(chunk)} flights: loop {got['loop']:6.1f} s, 1 worker {got[1]:6.1f} s, "
                  f"2 workers {got[2]:6.1f} s; load {os.getloadavg()[0]:.2f}", flush=True)
    finally:
        for c in clients.values():
            cluster = c.cluster
            c.close()
            cluster.close()
    load1 = os.getloadavg()
    n = len(tasks)
    print(f"plain loop      : {wall['loop']:7.1f} s  {n / wall['loop']:6.2f} flights/s")
    print(f"Dask, 1 worker  : {wall[1]:7.1f} s  {n / wall[1]:6.2f} flights/s")
    print(f"Dask, 2 workers : {wall[2]:7.1f} s  {n / wall[2]:6.2f} flights/s")
    med = sorted(r[0] for r in ratios)[len(ratios) // 2]
    med_o = sorted(r[1] for r in ratios)[len(ratios) // 2]
    print(f"speed-up 2 workers / 1 worker: {wall[1] / wall[2]:.2f}x (median of chunks {med:.2f}x; ideal 2.00x "
          "on 2 idle cores)")
    print(f"Dask overhead, 1 worker vs plain loop: {100 * (wall[1] / wall['loop'] - 1):+.1f} % "
          f"(median of chunks {100 * med_o:+.1f} %)")
    print(f"flight real-time factor (plain loop): {n * spec.duration / wall['loop']:.0f}x")
    print(f"load average after: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    full = spec.cases * len(spec.controllers)
    print(f"estimate for the whole spec ({full} flights) on 2 workers: {full / (n / wall[2]) / 60:.0f} min")
    return 0


if __name__ == "__main__":
    sys.exit(main())
