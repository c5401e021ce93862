"""controller/autopilot/modes/manual.py: POSITION and ALTITUDE flown by MANUAL_CONTROL sticks."""

from __future__ import annotations


import numpy as np

from autopilot_sim import airborne
from controller.model.enums import Command, Mode, Result
from controller.transport.wire import ManualControlMsg

CENTRE = ManualControlMsg(0.0, 0.0, 0.0, 0.0)


def stick(sim, msg, seconds, every=0.05):
    """Send ``msg`` every ``every`` s of simulated time for ``seconds``."""
    for _ in range(int(round(seconds / every))):
        sim.ap.handle_setpoint(msg)
        sim.run(every)


def test_position_mode_needs_sticks_moves_with_them_and_holds_when_centred():
    sim = airborne(5.0)
    assert sim.cmd(Command.SET_MODE, p1=float(Mode.POSITION)).result == Result.TEMPORARILY_REJECTED  # no sticks yet
    sim.ap.handle_setpoint(CENTRE)
    assert sim.cmd(Command.SET_MODE, p1=float(Mode.POSITION)).result == Result.ACCEPTED
    start = sim.plant.x[0:3].copy()
    stick(sim, ManualControlMsg(0.5, 0.0, 0.0, 0.0), 6.0)  # half forward: north at up to 5 m/s (facing north)
    assert sim.plant.x[3] > 3.0 and sim.plant.x[0] > start[0] + 10.0
    stick(sim, CENTRE, 6.0)
    held = sim.plant.x[0:3].copy()
    stick(sim, CENTRE, 4.0)
    assert np.linalg.norm(sim.plant.x[0:3] - held) < 0.05 and np.linalg.norm(sim.plant.x[3:6]) < 0.05
    stick(sim, ManualControlMsg(0.0, 0.0, 1.0, 0.0), 3.0)  # full throttle: climb at up to 3 m/s
    assert sim.plant.x[5] < -2.0
    stick(sim, ManualControlMsg(0.0, 0.0, 0.0, 1.0), 2.0)  # full yaw stick: turn right at up to 150 deg/s
    assert sim.plant.x[11] > 1.0
    assert sim.ap.mode == Mode.POSITION


def test_no_sticks_for_com_rc_loss_t_holds_and_says_so():
    sim = airborne(5.0)
    sim.ap.handle_setpoint(CENTRE)
    sim.cmd(Command.SET_MODE, p1=float(Mode.POSITION))
    stick(sim, ManualControlMsg(0.3, 0.0, 0.0, 0.0), 2.0)
    sim.run(0.6)  # COM_RC_LOSS_T 0.5 s
    assert sim.ap.mode == Mode.HOLD
    assert any(t.startswith("manual control lost") for t in sim.texts)


def test_altitude_mode_holds_altitude_and_coasts_horizontally():
    sim = airborne(5.0)
    sim.ap.handle_setpoint(CENTRE)
    assert sim.cmd(Command.SET_MODE, p1=float(Mode.ALTITUDE)).result == Result.ACCEPTED
    stick(sim, ManualControlMsg(0.0, 1.0, 0.0, 0.0), 2.0)  # full right: accelerate east
    v_end = sim.plant.x[4]
    assert v_end > 2.0
    stick(sim, CENTRE, 2.0)
    assert 0.2 < sim.plant.x[4] < v_end  # coasting, slowing down, not stopped
    assert abs(sim.plant.x[2] + 5.0) < 0.2  # altitude held
