"""What the wire costs per lockstep step: the state out, the command back, both checked, in one run.

    python benchmarks/bench_wire.py [--chunks 15] [--steps 3000] [--against DIR]

One step of the lockstep packs and unpacks three payloads: the simulator
encodes the state (``wire.encode_state``, or ``World.encode_state`` for a
``SensedStateMsg`` with the period's sensor samples), the controller's
``ControlLoop.on_state`` checks it and packs the ``CommandMsg`` reply (with a
pilot that returns a constant command, so the figure is the wire's and the
loop's, not a control law's), and the simulator's ``parse_command`` checks the
reply. Each figure is the median over chunks of the mean time per step.

``--against DIR`` runs the same measurement on another checkout (its root
directory) in a subprocess, chunk for chunk interleaved with this one, and
prints the ratio of the medians (this tree / the other): how a change to the
wire moved the per-step cost, measured in one run on one machine.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _measure(steps: int) -> dict[str, float]:
    """Seconds per step for the plain and the sensed state, one chunk of ``steps``."""
    import numpy as np

    from controller.scenario import load_scenario
    from controller.transport import wire
    from controller.transport.node import ControlLoop
    from sitl.physics.plant import Plant
    from sitl.physics.world import World
    from sitl.runtime.lockstep import parse_command
    from sitl.sensors.suite import SensorConfig

    sc = load_scenario("paper")

    class _Constant:
        thread_safe = True
        events: list = []

        def reset(self, t, x):
            pass

        def step(self, seq, t, x, on_ground):
            return sc.vehicle.hover_thrust, (0.0, 0.0, 0.0)

        def prepare(self, t):
            pass

    world = World(Plant.from_scenario(sc), sensors=SensorConfig(), seed=2)
    for _ in range(50):  # a few periods in: every sensor has a sample
        world.step(sc.vehicle.hover_thrust, np.zeros(3), 2)
    x = world.x.copy()
    t_start = world.t  # the samples' times are up to here: a state at or after it takes them
    out = {}
    for name, encode in (("StateMsg", wire.encode_state), ("SensedStateMsg", world.encode_state)):
        loop = ControlLoop(_Constant())
        for k in range(20):  # warm: the numba kernels compiled or loaded from their cache
            loop.on_state(encode(k, t_start + k * 0.002, x, False, t_start + k * 0.002 + 0.002))
        loop = ControlLoop(_Constant())
        t0 = time.perf_counter()
        for k in range(steps):
            t = t_start + k * 0.002
            payload = encode(k, t, x, False, t + 0.002)
            reply = loop.on_state(payload)
            verdict, _ = parse_command(reply, k, t)
        out[name] = (time.perf_counter() - t0) / steps
        assert verdict == 0 and loop.steps == steps, (verdict, loop.steps)
    return out


def _child(steps: int) -> None:
    """One chunk in this process, printed as JSON (the ``--against`` side)."""
    print(json.dumps(_measure(steps)), flush=True)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--chunks", type=int, default=15)
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--against", type=Path, default=None, help="another checkout's root, measured interleaved")
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        _child(args.steps)
        return 0
    trees = [ROOT] + ([args.against.resolve()] if args.against else [])
    runs: dict[Path, list[dict[str, float]]] = {t: [] for t in trees}
    for _ in range(args.chunks):
        for tree in trees:  # each chunk in a fresh process of its own tree, interleaved
            env = {**os.environ, "PYTHONPATH": str(tree)}
            res = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_wire.py"), "--child",
                                  "--steps", str(args.steps)], env=env, capture_output=True, text=True,
                                 check=True, cwd=tree)
            runs[tree].append(json.loads(res.stdout.splitlines()[-1]))
    med = {t: {k: statistics.median(r[k] for r in rs) for k in rs[0]} for t, rs in runs.items()}
    for tree in trees:
        print(f"{tree}: " + ", ".join(f"{k} {v * 1e6:.2f} us/step" for k, v in med[tree].items()))
    if args.against:
        mine, other = med[ROOT], med[trees[1]]
        print("ratio (this tree / the other): " + ", ".join(f"{k} {mine[k] / other[k]:.3f}" for k in mine))
    return 0


if __name__ == "__main__":
    sys.exit(main())
