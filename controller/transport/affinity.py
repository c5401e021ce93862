"""Pin a lockstep process to one CPU core.

In lockstep the simulator and the controller take turns and both poll while
they wait; on separate cores neither evicts the other's caches, which is
worth about 5% of a step here (``benchmarks/bench_lockstep.py --pin``).
"""

from __future__ import annotations

import os

__all__ = ["add_cpu_argument", "pin"]


def add_cpu_argument(parser) -> None:
    parser.add_argument("--cpu", type=int, default=None, metavar="N",
                        help="pin this process to CPU core N (lockstep: put simulator and controller on different cores)")


def pin(cpu: int | None) -> None:
    """Restrict this process to core ``cpu`` (no-op for None, or where unsupported)."""
    if cpu is None or not hasattr(os, "sched_setaffinity"):
        return
    n = os.cpu_count() or 1
    if not 0 <= cpu < n:
        raise ValueError(f"--cpu {cpu}: this machine has cores 0..{n - 1}")
    try:
        os.sched_setaffinity(0, {cpu})
    except OSError as exc:
        raise ValueError(f"--cpu {cpu}: {exc.strerror}") from exc
