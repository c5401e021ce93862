"""In-process real-time factor of the paper scenario, and the per-step costs behind it.

    python benchmarks/bench_inprocess.py [--duration 100] [--ratio 0.9] [--variant repaired]

Prints, measured in one run: the plant's cost per 1 ms RK4 step (``n=1`` and
``n=2`` per call), the controller's cost per update, the reference sampling
and diagnostics costs, and the real-time factor of a full in-process flight
of Section VI (1 kHz plant, 500 Hz control). Target: >= 20x real time.
Not a test: nothing here asserts on wall-clock speed.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from controller.scenario import load_scenario, make_controller, make_trajectory  # noqa: E402
from sitl.runtime.inprocess import fly_in_process  # noqa: E402
from sitl.paper import make_plant  # noqa: E402

TARGET_RTF = 20.0


def _per_call(fn, n: int, repeat: int = 5) -> float:
    """Best-of-``repeat`` seconds per call of ``fn`` over ``n`` calls."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=100.0, help="simulated seconds of the full flight")
    ap.add_argument("--ratio", type=float, default=0.9, help="m0/m of the nominal model")
    ap.add_argument("--variant", default="repaired", choices=("repaired", "paper"))
    args = ap.parse_args(argv)

    sc = load_scenario("paper")
    idx = min(range(len(sc.mass_ratios)), key=lambda i: abs(sc.mass_ratios[i] - args.ratio))
    name = f"wang_su_{args.variant}"
    n_sub = round(sc.control_dt / sc.plant_dt)

    # warm-up: load or compile every kernel
    fly_in_process(make_plant(sc), make_controller(sc, name, idx), make_trajectory(sc), 0.1, sc.control_dt)

    # a representative state and reference from inside the flight
    plant = make_plant(sc)
    ctrl = make_controller(sc, name, idx)
    traj = make_trajectory(sc)
    log = fly_in_process(plant, ctrl, traj, 20.0, sc.control_dt)
    x = plant.x
    ref = traj.sample(plant.t)
    T, tq = ctrl.update(plant.t, x, ref)

    N = 20000
    c_plant1 = _per_call(lambda: plant.step(T, tq, 1), N)
    c_plant2 = _per_call(lambda: plant.step(T, tq, n_sub), N)
    c_ctrl = _per_call(lambda: ctrl.update(plant.t, x, ref), N)
    c_ref = _per_call(lambda: traj.sample(12.34), N)
    c_diag = _per_call(ctrl.diagnostics, N)
    c_x = _per_call(lambda: plant.x, N)

    others = {}
    for other in ("se3", "backstepping"):
        try:
            c = make_controller(sc, other, idx)
            c.reset(0.0, x)
            c.update(0.0, x, ref)
            others[other] = _per_call(lambda: c.update(0.0, x, ref), N)
        except (ImportError, KeyError):
            pass

    # the full flight
    plant = make_plant(sc)
    ctrl = make_controller(sc, name, idx)
    cpu0 = time.process_time()
    log = fly_in_process(plant, ctrl, traj, args.duration, sc.control_dt)
    cpu = time.process_time() - cpu0
    rtf = log.real_time_factor
    periods = log.t.size
    per_period = log.wall_time / periods

    us = 1e6
    print(f"paper scenario, {name}, m0/m = {sc.mass_ratios[idx]:g}: plant {sc.plant_dt * 1e3:g} ms RK4, "
          f"control {sc.control_dt * 1e3:g} ms ({n_sub} plant steps per period)")
    print(f"  plant.step(n=1)            {c_plant1 * us:7.2f} us per call  = {c_plant1 * us:6.2f} us per 1 ms step")
    print(f"  plant.step(n={n_sub})            {c_plant2 * us:7.2f} us per call  = {c_plant2 / n_sub * us:6.2f} us per 1 ms step")
    print(f"  controller.update          {c_ctrl * us:7.2f} us")
    for k, v in others.items():
        print(f"    ({k + '.update)':22s} {v * us:7.2f} us")
    print(f"  trajectory.sample          {c_ref * us:7.2f} us")
    print(f"  controller.diagnostics     {c_diag * us:7.2f} us")
    print(f"  plant.x (copy)             {c_x * us:7.2f} us")
    parts = c_plant2 + c_ctrl + c_ref + c_diag + c_x
    print(f"  sum of the parts           {parts * us:7.2f} us per control period "
          f"(plant {c_plant2 / parts:.0%}, controller {c_ctrl / parts:.0%})")
    print(f"  fly_in_process(): {periods} periods in {log.wall_time:.3f} s = {per_period * us:.2f} us per period "
          f"(loop and logging {max(0.0, per_period - parts) * us:.2f} us)")
    print(f"  real-time factor (in-process, {args.duration:g} s simulated): {rtf:.1f}x   "
          f"(target >= {TARGET_RTF:g}x: {'met' if rtf >= TARGET_RTF else 'NOT met'}; "
          f"ratio to target {rtf / TARGET_RTF:.2f})")
    print(f"  real-time factor on this process's CPU time: {args.duration / cpu:.1f}x "
          f"(wall / CPU = {log.wall_time / cpu:.2f}: >1 means the cores were shared)")
    print(f"  RMS position error t >= {sc.rms_window_start:g} s: {np.round(log.rms(sc.rms_window_start), 4).tolist()} m")
    print(f"  compute-only bound (parts alone): {sc.control_dt / parts:.1f}x real time")
    la = os.getloadavg()
    print(f"  load average {la[0]:.2f} on {os.cpu_count()} cores (figures above scale with other load on the machine)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
