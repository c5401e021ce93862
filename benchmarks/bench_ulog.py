"""The flight log's cost: the writer's time per control step against a lockstep step, in ONE run.

    python benchmarks/bench_ulog.py [--chunks 6] [--chunk-s 2.0] [--full-rate] [--truth]

Prints:

1. how a step's records could be packed, per record (the choice of
   :mod:`controller.flightlog.ulog`): ``struct.Struct.pack_into`` into one
   buffer (what the logger does), ``struct.pack`` into a list joined later,
   a row of a numpy structured array written in batches;
2. two stepped vehicles side by side (:class:`sitl.api.Vehicle`, the EKF on
   the simulated sensors as ``vtol-sitl fly`` flies; ``--truth``: the true
   state, no sensors), one writing ``flight.ulg``, one not, flying the same
   takeoff and hold, their clocks run in interleaved chunks: the lockstep
   step of each (wall time of a chunk over its steps, the median of the chunks);
3. the writer's own time per step, measured inside the controller process
   (``FlightLogger.step`` timed with ``thread_time_ns``, its thread's CPU
   time, less the clocks' own reads, and with ``perf_counter_ns``, said in
   the controller's log at its close), and its ratio to the lockstep step:
   the CPU figure is the one kept under 5 % (the wall figure also counts the
   waits for the GIL, which zenoh's threads hold, and for a core). The writer runs after the command is sent, while
   the simulator integrates, so the end-to-end difference (2) can be smaller
   than its cost; both are printed.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from controller.flightlog.topics import BY_NAME  # noqa: E402
from controller.flightlog.ulog import data_struct  # noqa: E402


def packing(n: int = 20000) -> dict[str, float]:
    """us per record of vehicle_local_position (46 fields) packed three ways."""
    fmt = BY_NAME["vehicle_local_position"].format
    s = data_struct(fmt)
    row = (s.size - 3, 68, 1) + tuple(
        0 if c in "BbHhIiQq?" else 0.5 for c in s.format.lstrip("<")[3:] if not c.isdigit())
    buf = bytearray(s.size * n)
    t0 = time.perf_counter()
    pos = 0
    for _ in range(n):
        s.pack_into(buf, pos, *row)
        pos += s.size
    into = (time.perf_counter() - t0) / n * 1e6
    parts = []
    t0 = time.perf_counter()
    for _ in range(n):
        parts.append(s.pack(*row))
    b"".join(parts)
    joined = (time.perf_counter() - t0) / n * 1e6
    codes = re.findall(r"(\d*)([a-zA-Z?])", s.format.lstrip("<"))
    dt = np.dtype([(f"f{i}", f"<{int(k or 1)}{c}" if c == "s" else ("<" + c) if c != "?" else "?")
                   for i, (k, c) in enumerate(codes) for _ in range(1 if c == "s" else int(k or 1))], align=False)
    arr = np.zeros(n, dtype=dt)
    t0 = time.perf_counter()
    for i in range(n):
        arr[i] = row
    arr.tobytes()
    batch = (time.perf_counter() - t0) / n * 1e6
    return {"struct.pack_into one buffer": into, "struct.pack, joined": joined, "numpy structured rows, batch": batch}


def timer_overhead(n: int = 200_000) -> float:
    """us of CPU time that the profile's own clock reads add to each step's measured CPU time: the same reads
    around nothing, as ``FlightLogger.step`` makes them."""
    tt, pc = time.thread_time_ns, time.perf_counter_ns
    cpu = 0
    for _ in range(n):
        c0 = tt()
        pc()
        pc()
        cpu += tt() - c0
    return cpu / n / 1e3


def _script(v) -> None:
    v.gcs.arm(check=True)
    v.run_for(0.3)
    v.gcs.takeoff(4.0, check=True)
    v.run_for(5.0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--chunks", type=int, default=6)
    ap.add_argument("--chunk-s", type=float, default=2.0, help="simulated s per chunk")
    ap.add_argument("--full-rate", action="store_true", help="log every topic every step")
    ap.add_argument("--truth", action="store_true", help="fly on the true state, no sensors")
    args = ap.parse_args()

    print("packing one record (vehicle_local_position, 46 fields), us:")
    for k, v in packing().items():
        print(f"  {k:32s} {v:6.2f}")

    os.environ["VTOL_ULOG_PROFILE"] = "1"  # the controllers time their logger
    from sitl.api import CONTROL_DT_S, Vehicle

    env = {} if args.truth else {"estimator": "ekf", "sensors": True}
    work = Path(tempfile.mkdtemp(prefix="bench-ulog-"))
    with Vehicle(artifacts=work / "on", ulog_full_rate=args.full_rate, **env) as on, \
            Vehicle(artifacts=work / "off", ulog=False, **env) as off:
        for v in (on, off):
            _script(v)
        steps = int(round(args.chunk_s / CONTROL_DT_S))
        per = {"on": [], "off": []}
        for _ in range(args.chunks):
            for name, v in (("on", on), ("off", off)):
                t0 = time.perf_counter()
                v.run_for(args.chunk_s)
                per[name].append((time.perf_counter() - t0) / steps * 1e6)
        size = on.ulog.stat().st_size
        sim_s = on.t
    text = "\n".join(p.read_text(errors="replace") for p in (work / "on" / "logs").glob("controller-*.log"))
    m = re.findall(r"flight log: (\d+) steps, ([0-9.]+) us per step, ([0-9.]+) us CPU", text)
    if not m:
        print("the controller did not say its logger's cost (logs in", work / "on" / "logs", ")")
        return 1
    n_steps, wall_us, cpu_us = int(m[-1][0]), float(m[-1][1]), float(m[-1][2])
    clocks = timer_overhead()
    writer_us = max(cpu_us - clocks, 0.0)
    step_on, step_off = statistics.median(per["on"]), statistics.median(per["off"])
    what = ("full rate" if args.full_rate else "PX4's intervals") + (", truth" if args.truth else ", EKF + sensors")
    print(f"\nlockstep step ({what}; median of {args.chunks} chunks of {steps} steps, interleaved):")
    print(f"  with the flight log    {step_on:8.1f} us   (chunks {', '.join(f'{x:.0f}' for x in per['on'])})")
    print(f"  without                {step_off:8.1f} us   (chunks {', '.join(f'{x:.0f}' for x in per['off'])})")
    print(f"  end-to-end difference  {100 * (step_on / step_off - 1):+7.1f} %")
    print(f"\nthe writer in the controller, per step over {n_steps} steps:")
    print(f"  CPU time of its thread {writer_us:8.2f} us   ({cpu_us:.2f} measured, less {clocks:.2f} us of the two clocks' reads)")
    print(f"  wall time              {wall_us:8.2f} us   (also the waits for the GIL and for a core)")
    print(f"writer / lockstep step: {100 * writer_us / step_off:.2f} % CPU (of the step without the log), "
          f"{100 * wall_us / step_off:.2f} % wall")
    print(f"flight.ulg: {size / 1024:.0f} KiB for {sim_s:.1f} s simulated ({size / 1024 / sim_s:.1f} KiB/s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
