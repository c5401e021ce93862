"""The autopilot flying the real plant on the EKF and the simulated sensors in one loop: a helper for the tests.

The lockstep's order, as a controller process runs it (:class:`controller.transport.node.ControlLoop`):
state ``k`` and the period's samples -> ``Ekf.update(t, x, meas, landed=on_ground)`` -> the autopilot's
step on the estimate -> failures requested meanwhile take effect -> the world integrates. Not a test module.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from controller.autopilot.manager import Autopilot
from controller.estimation.ekf import Ekf
from controller.model.enums import Mode
from controller.scenario import load_scenario, make_controller
from controller.transport.wire import CommandRequest
from sitl.physics.world import World
from sitl.runtime.server import build_plant
from sitl.sensors.failures import FailureSettings
from sitl.sensors.suite import SensorConfig

DT = 0.002
_SC = load_scenario("paper")
_INDEX = list(_SC.mass_ratios).index(1.0)


class EkfSim:
    """World (plant, sensors) + EKF + Autopilot in the lockstep's order (module docstring).

    Each period's true state, estimate, health and mode are kept in :attr:`log` (every ``every`` periods);
    each function in :attr:`observers` is called every period after the autopilot's step with
    ``(t, x, estimate, measurements, on_ground)``, as the controller node hands them to its flight log.
    """

    def __init__(self, seed: int = 0, sensors: SensorConfig = SensorConfig(), every: int = 5) -> None:
        self.world = World(build_plant(), sensors=sensors, seed=seed)
        self.world.failures.settings = FailureSettings(enabled=1.0)
        self.ekf = Ekf()
        self.ap = Autopilot(make_controller(_SC, "wang_su_repaired", _INDEX), _SC.nominal(_INDEX))
        w = self.world
        self.ap.reset(w.t, w.x)
        self.ekf.reset(w.t, w.x)
        self.ap.bind_estimator(self.ekf.health)
        self.seq = 0
        self.every = every
        self.texts: list[str] = []
        self.t, self.x, self.xe, self.P, self.mode = [], [], [], [], []
        self.health = []
        self.observers: list = []

    def run(self, seconds: float, until=None) -> bool:
        w = self.world
        for _ in range(int(round(seconds / DT))):
            t, x = w.t, w.x
            xe = self.ekf.update(t, x, w.measurements, landed=w.on_ground)
            T, tq = self.ap.step(self.seq, t, xe, w.on_ground)
            for f in self.observers:
                f(t, x, xe, w.measurements, w.on_ground)
            if self.seq % self.every == 0:
                self.t.append(t)
                self.x.append(x)
                self.xe.append(xe.copy())
                self.P.append(self.ekf.covariance[0:3, 0:3])
                self.mode.append(self.ap.mode)
                self.health.append(self.ekf.health())
            self.seq += 1
            if w.failures.pending:
                w.failures.take_effect()
            w.step(T, tq, int(round(DT / w.dt)))
            self.texts += [e.text for e in self.ap.drain_events()]
            if until is not None and until(self):
                return True
        return False

    def cmd(self, command, **kw):
        return self.ap.handle_command(CommandRequest(command, **kw))

    def inject(self, unit: int, kind: int, instance: int = 0):
        return self.world.failures.apply(unit, kind, instance)

    def hovering(self, altitude: float) -> "EkfSim":
        from controller.model.enums import Command

        self.run(0.1)
        assert self.cmd(Command.ARM).result == 0
        assert self.cmd(Command.TAKEOFF, p1=altitude).result == 0
        assert self.run(60.0, until=lambda s: s.ap.mode == Mode.HOLD)
        self.run(2.0)
        return self

    def arrays(self) -> dict[str, np.ndarray]:
        return {"t": np.array(self.t), "x": np.array(self.x), "xe": np.array(self.xe), "P": np.array(self.P)}

    @property
    def altitude(self) -> float:
        return -float(self.world.x[2])


def replace_settings(sim: EkfSim, **kw) -> None:
    sim.ap._ctx.settings = dataclasses.replace(sim.ap.settings, **kw)
