"""Pin a lockstep process's loop to one CPU core, zenoh's own threads left free.

In lockstep the simulator and the controller take turns and both poll while
they wait; on separate cores neither evicts the other's caches. zenoh's
runtime threads (``rx-*``, ``acc-*``, ``net-*``) do about as much work per step
as the loop and must not share its core: :func:`pin` pins the calling thread
(and the threads it starts afterwards), so call it after the zenoh session is
open and zenoh's threads keep every core. Pinning the whole process cost
~18 % of a step (``benchmarks/bench_lockstep.py --two-only --free-zenoh-threads``
against the whole process pinned, paired runs with ``farm-bench``).
"""

from __future__ import annotations

import os

__all__ = ["add_cpu_argument", "pin"]


def _core(text: str) -> int:
    """``--cpu``'s value: a core of this machine, checked when the arguments are parsed (before any session)."""
    import argparse

    try:
        cpu = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--cpu {text!r}: not a core number") from None
    n = os.cpu_count() or 1
    if not 0 <= cpu < n:
        raise argparse.ArgumentTypeError(f"--cpu {cpu}: this machine has cores 0..{n - 1}")
    return cpu


def add_cpu_argument(parser) -> None:
    parser.add_argument("--cpu", type=_core, default=None, metavar="N",
                        help="pin this process's loop to CPU core N (lockstep: put simulator and controller on "
                             "different cores; zenoh's threads stay free)")


def pin(cpu: int | None) -> None:
    """Restrict the calling thread, and the threads it starts from now on, to core ``cpu``.

    No-op for None, or where unsupported. Threads started before (zenoh's,
    when the session is already open) keep their cores.
    """
    if cpu is None or not hasattr(os, "sched_setaffinity"):
        return
    n = os.cpu_count() or 1
    if not 0 <= cpu < n:
        raise ValueError(f"--cpu {cpu}: this machine has cores 0..{n - 1}")
    try:
        os.sched_setaffinity(0, {cpu})
    except OSError as exc:
        raise ValueError(f"--cpu {cpu}: {exc.strerror}") from exc
