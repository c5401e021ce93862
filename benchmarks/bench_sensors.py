"""What sensors, wind and the EKF cost per 2 ms control period, measured in one run.

    python benchmarks/bench_sensors.py [--chunks 10] [--steps 2000]

Each figure is the median over interleaved chunks of the mean time per
control period (paper scenario, 1 kHz plant, 500 Hz control):

- the plant alone (``Plant.step``, two RK4 steps) against the plant with the
  sensors (``World`` with PX4's SITL sensors) and with sensors and moderate
  Dryden turbulence (the wind, its drag at every RK4 stage);
- the state message: ``StateMsg`` against ``SensedStateMsg``, encoded by the
  simulator and taken by the controller's ``ControlLoop.on_state``
  (decode, checks, estimator, pilot) with the truth and with the EKF;
- the EKF update alone (``Ekf.update`` on recorded samples) beside the
  repaired Wang-Su law's update.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from controller.autopilot.pilot import TrackPilot  # noqa: E402
from controller.estimation.ekf import Ekf  # noqa: E402
from controller.scenario import load_scenario, make_controller, make_trajectory  # noqa: E402
from controller.transport import wire  # noqa: E402
from controller.transport.node import ControlLoop  # noqa: E402
from sitl.physics.wind import WindParams  # noqa: E402
from sitl.physics.world import World  # noqa: E402
from sitl.physics.factory import build_plant  # noqa: E402
from sitl.sensors.suite import SensorConfig  # noqa: E402

SC = load_scenario("paper")
T0 = SC.vehicle.hover_thrust
TORQUE = np.zeros(3)


def _per_step(fn, n: int) -> float:
    w = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - w) / n


def _stepper(plant):
    return lambda: plant.step(T0, TORQUE, 2)


def _payloads(n: int, sensors: bool) -> list[bytes]:
    """``n`` state payloads the simulator sends along the spiral (hover thrust: the law's reply is not fed back)."""
    plant = build_plant(SC)
    w = World(plant, sensors=SensorConfig(), seed=0) if sensors else plant
    enc = w.encode_state if sensors else wire.encode_state
    out = []
    for k in range(n):
        out.append(enc(k, w.t, w.x, w.on_ground, w.t_after(2)))
        w.step(T0, TORQUE, 2)
    return out


class Loop:
    """``ControlLoop.on_state`` over recorded payloads: decode, checks, estimator, pilot, reply."""

    def __init__(self, payloads: list[bytes], estimator=None) -> None:
        self.payloads = payloads
        self.estimator = estimator
        self.fresh()

    def fresh(self) -> None:
        pilot = TrackPilot(make_controller(SC, "wang_su_repaired", 1), make_trajectory(SC))
        self.loop = ControlLoop(pilot, estimator=self.estimator if self.estimator is None else Ekf())
        self.i = 0

    def __call__(self) -> None:
        if self.i == len(self.payloads):
            self.fresh()
        self.loop.on_state(self.payloads[self.i])
        self.i += 1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--chunks", type=int, default=10)
    ap.add_argument("--steps", type=int, default=2000, help="control periods per chunk")
    a = ap.parse_args()
    n = a.steps
    wind = WindParams(turbulence="moderate")
    subjects = {
        "plant": _stepper(build_plant(SC)),
        "world, sensors": _stepper(World(build_plant(SC), sensors=SensorConfig(), seed=0)),
        "world, sensors + wind": _stepper(World(build_plant(SC, wind=wind), sensors=SensorConfig(), wind=wind, seed=0)),
    }
    x = SC.initial_state
    world = World(build_plant(SC), sensors=SensorConfig(), seed=0)
    subjects["encode StateMsg"] = lambda: wire.encode_state(1, 0.5, x, False, 0.502)
    subjects["encode SensedStateMsg"] = lambda: world.encode_state(1, 0.5, x, False, 0.502)
    plain, sensed = _payloads(2 * n, False), _payloads(2 * n, True)
    subjects["on_state StateMsg, truth"] = Loop(plain)
    subjects["on_state SensedStateMsg, truth"] = Loop(sensed)
    subjects["on_state SensedStateMsg, EKF"] = Loop(sensed, estimator="ekf")
    recorded = []
    w2 = World(build_plant(SC), sensors=SensorConfig(), seed=1)
    for _ in range(2 * n + 1):
        recorded.append((w2.t, w2.x, w2.measurements.copy()))
        w2.step(T0, TORQUE, 2)
    ekf = Ekf()
    ekf.reset(recorded[0][0], recorded[0][1])
    it = {"i": 0}

    def ekf_update() -> None:
        i = it["i"] = (it["i"] + 1) % len(recorded)
        if i == 0:
            ekf.reset(recorded[0][0], recorded[0][1])
        t, xx, meas = recorded[i]
        ekf.update(t, xx, meas)

    subjects["EKF update"] = ekf_update
    law = make_controller(SC, "wang_su_repaired", 1)
    law.reset(0.0, x)
    ref = make_trajectory(SC).sample(0.0)
    subjects["Wang-Su law update"] = lambda: law.update(0.0, x, ref)
    for fn in subjects.values():  # compile / warm
        _per_step(fn, 200)
    out = {k: [] for k in subjects}
    for _ in range(a.chunks):
        for k, fn in subjects.items():
            out[k].append(_per_step(fn, n))
    med = {k: statistics.median(v) * 1e6 for k, v in out.items()}
    print(f"vtol-sitl sensor benchmark: paper scenario, per 2 ms control period, medians of {a.chunks} interleaved "
          f"chunks of {n}; {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    for k, v in med.items():
        print(f"  {k:34s}: {v:7.2f} us")
    print(f"  => sensors in the simulator        : +{med['world, sensors'] - med['plant']:.2f} us per period "
          f"(+{med['world, sensors + wind'] - med['plant']:.2f} us with the wind), "
          f"+{med['encode SensedStateMsg'] - med['encode StateMsg']:.2f} us to encode")
    print(f"  => the EKF in the controller       : +{med['on_state SensedStateMsg, EKF'] - med['on_state StateMsg, truth']:.2f}"
          f" us per period (decode +{med['on_state SensedStateMsg, truth'] - med['on_state StateMsg, truth']:.2f} us, "
          f"EKF update {med['EKF update']:.2f} us)")


if __name__ == "__main__":
    main()
