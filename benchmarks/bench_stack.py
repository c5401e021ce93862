"""The stack's headline figures, each the median of N runs with the spread, from one command.

Per run: the two-process lockstep (x real time) and its transport overhead
over the raw zenoh round trip (measured interleaved, as ``bench_lockstep.py``
does), ``vtol-sitl fly missions/paper-spiral.waypoints`` on the true state and
on the EKF (its default; x real time from ``--json``, the adapter included),
and the stack's start until the first HEARTBEAT a ground station hears. Beside
them, the limit this machine allows a lockstep step (2 ms over the raw round
trip plus both sides' work, the in-memory step) and each speed's share of it.

    python benchmarks/bench_stack.py [--runs 5]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import bench_lockstep as bl  # noqa: E402

from controller.transport.ports import free_udp_port  # noqa: E402
from link.gcs import GroundStation  # noqa: E402
from sitl.runtime.launcher import Stack, StackOptions  # noqa: E402


def lockstep(steps: int, chunks: int) -> tuple[float, float, float]:
    """(x real time of the two-process step, overhead / raw RTT, the limit), medians of interleaved chunks.

    The limit is what this machine allows a lockstep step: ``2 ms / (raw round trip + both sides' work)``,
    the work being the in-memory step (the simulator and the controller, serially, with their messages
    encoded and decoded).
    """
    raw, mem, two = bl.RawPinger(), bl.InMemory(), bl.TwoProcess()
    try:
        m = bl.interleaved({"raw": raw.round_trips, "mem": mem.steps, "two": two.steps},
                           {"raw": steps, "mem": steps, "two": steps}, chunks)
    finally:
        raw.close()
        two.close()
    return bl.CONTROL_DT / m["two"], (m["two"] - m["mem"]) / m["raw"], bl.CONTROL_DT / (m["raw"] + m["mem"])


def time_flight(folder: Path, *extra: str) -> float:
    """x real time of ``vtol-sitl fly`` of the paper spiral (from its ``--json``)."""
    js = folder / "fly.json"
    subprocess.run([sys.executable, "-m", "sitl.cli", "fly", "missions/paper-spiral.waypoints", "--output",
                    str(folder / "fly"), "--json", str(js), "--no-plots", "--no-progress", *extra],
                   cwd=ROOT, check=True, capture_output=True, timeout=900)
    return float(json.loads(js.read_text())["realtime_factor"])


def startup(folder: Path) -> float:
    """s from starting the three processes to the first HEARTBEAT at a ground station."""
    port = free_udp_port()
    gcs = GroundStation(f"udpin:127.0.0.1:{port}")
    stack = Stack(StackOptions(speed=1.0, gcs_port=port, mavsdk=False, fixed_vehicle_ports=False,
                               log_dir=folder / "logs"))
    try:
        t0 = time.monotonic()
        stack.start()
        gcs.wait_heartbeat(60.0)
        return time.monotonic() - t0
    finally:
        stack.stop()
        gcs.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--steps", type=int, default=1000, help="control periods per lockstep chunk")
    ap.add_argument("--chunks", type=int, default=10, help="interleaved chunks per lockstep measurement")
    a = ap.parse_args()
    bl.PIN = len(os.sched_getaffinity(0)) >= 2
    if bl.PIN:
        bl.pin_here(0)
    figures: dict[str, list[float]] = {k: [] for k in ("two", "ratio", "limit", "fly_truth", "fly_ekf", "startup")}
    with tempfile.TemporaryDirectory(prefix="vtol-bench-") as d:
        for k in range(a.runs):
            two, ratio, limit = lockstep(a.steps, a.chunks)
            figures["two"].append(two)
            figures["ratio"].append(ratio)
            figures["limit"].append(limit)
            figures["fly_truth"].append(time_flight(Path(d), "--estimator", "truth", "--no-sensors"))
            figures["fly_ekf"].append(time_flight(Path(d)))
            figures["startup"].append(startup(Path(d) / f"s{k}"))
            print(f"run {k + 1}/{a.runs}: " + ", ".join(f"{n} {v[-1]:.2f}" for n, v in figures.items()), flush=True)
    print(f"vtol-sitl stack benchmark: median of {a.runs} runs [min-max]; {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.2f}")
    labels = {"two": ("two-process lockstep", "x real time", ">= 20"),
              "ratio": ("transport overhead / raw RTT", "", "<= 1.3"),
              "limit": ("limit: 2 ms / (raw RTT + work)", "x real time", ""),
              "fly_truth": ("fly paper spiral, true state", "x real time", ""),
              "fly_ekf": ("fly paper spiral, EKF (default)", "x real time", ">= 15"),
              "startup": ("start to first HEARTBEAT", "s", "< 1.5")}
    for key, (label, unit, target) in labels.items():
        v = figures[key]
        print(f"  {label:34s}: {statistics.median(v):7.2f} {unit:12s} [{min(v):.2f}-{max(v):.2f}]"
              + (f"   target {target}" if target else ""))
    limit = statistics.median(figures["limit"])
    print(f"  share of the limit ({limit:.2f}x): lockstep {statistics.median(figures['two']) / limit:.0%}, "
          f"fly truth {statistics.median(figures['fly_truth']) / limit:.0%}, "
          f"fly EKF {statistics.median(figures['fly_ekf']) / limit:.0%} (its work is larger: the sensors and the EKF)")


if __name__ == "__main__":
    main()
