"""The autopilot flying the real plant in one loop, as the lockstep runs them: a helper for the mode tests.

Not a test module.
"""

from __future__ import annotations

from controller.autopilot.manager import Autopilot
from controller.laws.wang_su import WangSu
from controller.model.enums import Mode
from controller.model.vehicle import VehicleModel
from controller.transport.wire import CommandRequest
from sitl.physics.ground import Ground
from sitl.physics.plant import Plant
from sitl.runtime.inprocess import fly_pilot

DT = 0.002
TRUE = VehicleModel()
NOMINAL = TRUE.scaled(0.9)


class Sim:
    """Plant + autopilot in one loop, as the lockstep runs them (state k -> command k -> integrate)."""

    def __init__(self, ground=Ground(), x0=None, **kw):
        self.plant = Plant(TRUE, ground=ground, x0=x0)
        self.ap = Autopilot(WangSu(NOMINAL, dt=DT), NOMINAL, **kw)
        self.seq = 0
        self.errors = []  # position - reference while flying
        self.texts = []

    def run(self, seconds, until=None):
        """Fly ``seconds`` (:func:`sitl.runtime.inprocess.fly_pilot`); True when ``until(sim)`` held first."""
        p = self.plant

        def observe(seq, thrust, torque):
            flying = self.ap.mode in (Mode.TAKEOFF, Mode.MISSION, Mode.HOLD, Mode.LAND)
            ref = self.ap.reference
            if flying and not p.on_ground and ref is not None:
                self.errors.append(p.x[0:3] - ref[0:3])

        def after(seq):
            self.seq = seq
            self.texts += [e.text for e in self.ap.drain_events()]
            return until is not None and until(self)

        self.seq, held = fly_pilot(p, self.ap, seconds, control_dt=DT, seq=self.seq, observe=observe, after=after)
        return held

    def cmd(self, command, **kw):
        return self.ap.handle_command(CommandRequest(command, **kw))


def reached(texts):
    return [int(t.split()[-1]) for t in texts if t.startswith("reached item ")]


def modes(texts):
    return [t.split()[1].rstrip(":") for t in texts if t.startswith("mode ")]


def airborne_sim(alt: float = 5.0, **kw) -> Sim:
    """A Sim armed, taken off to ``alt`` m and holding there."""
    from controller.model.enums import Command

    sim = Sim(**kw)
    sim.run(0.1)
    assert sim.cmd(Command.ARM).result == 0
    assert sim.cmd(Command.TAKEOFF, p1=alt).result == 0
    assert sim.run(60.0, until=lambda s: s.ap.mode == Mode.HOLD)
    sim.run(1.0)
    return sim
