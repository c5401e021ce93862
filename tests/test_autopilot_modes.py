"""controller/autopilot/modes/: the registry, the mode interface, and the manager's switching and fallback."""

from __future__ import annotations

import numpy as np
import pytest

from controller.autopilot.manager import Autopilot
from controller.autopilot.modes import REGISTRY
from controller.autopilot.modes.base import FlightMode, ModeError, Transition
from controller.autopilot.modes.mission import MissionStart
from controller.autopilot.pilot import TrackPilot
from controller.laws.wang_su import WangSu
from controller.model.enums import Command, ItemKind, Mode, Result, Severity
from controller.model.state import state_vector
from controller.model.vehicle import VehicleModel
from controller.trajectory.base import Hover
from controller.transport.node import Pilot
from controller.transport.wire import CommandRequest, MissionItem, MissionRequest

NOMINAL = VehicleModel()


def autopilot() -> Autopilot:
    return Autopilot(WangSu(NOMINAL, dt=0.002), NOMINAL)


def hovering(ap: Autopilot, alt: float = 5.0, vel_ned=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Give ``ap`` a first state ``alt`` m up: it comes up in HOLD there (braking from ``vel_ned``)."""
    x = state_vector(pos_ned=(0.0, 0.0, -alt), vel_ned=vel_ned, thrust=NOMINAL.hover_thrust)
    ap.step(0, 0.0, x, False)
    return x


def test_every_mode_has_one_class_that_says_it_is_that_mode():
    assert set(REGISTRY) == set(Mode)
    for mode, cls in REGISTRY.items():
        assert issubclass(cls, FlightMode) and cls.mode == mode, mode


def test_idle_modes_do_not_fly_and_the_others_do():
    flying = {m for m, cls in REGISTRY.items() if cls.flying}
    assert flying == set(Mode) - {Mode.DISARMED, Mode.ARMED}


def test_autopilot_and_track_pilot_are_pilots_for_the_node():
    assert isinstance(autopilot(), Pilot)
    assert isinstance(TrackPilot(WangSu(NOMINAL), Hover((0.0, 0.0, -1.0))), Pilot)


def test_a_mode_starts_from_the_reference_in_force_no_step():
    ap = autopilot()
    x = hovering(ap, vel_ned=(2.0, 0.0, 0.0))  # HOLD brakes from 2 m/s north
    assert ap.mode == Mode.HOLD
    for k in range(1, 200):
        ap.step(k, k * 0.002, x, False)
    t = 199 * 0.002  # the last step: the switch happens at its time
    before = ap.plan.trajectory.sample(t)
    assert np.any(before[3:15] != 0.0)  # still braking
    assert ap.handle_command(CommandRequest(Command.LAND)).result == Result.ACCEPTED
    after = ap.plan.trajectory.sample(t)
    np.testing.assert_allclose(after, before, atol=1e-9)  # position .. snap and yaw: no step


def test_an_automatic_switch_that_cannot_start_falls_back_to_hold():
    ap = autopilot()
    hovering(ap)
    items = (MissionItem(ItemKind.WAYPOINT, 1, (3.0, 0.0, -5.0)),)
    assert ap.handle_mission(MissionRequest(7, items)).result == Result.ACCEPTED
    assert ap.handle_command(CommandRequest(Command.MISSION_START, p1=0.0)).result == Result.ACCEPTED
    assert ap.mode == Mode.MISSION
    ap.drain_events()
    ap.follow(Transition(Mode.MISSION, MissionStart(5)))  # no item 5: MISSION cannot start
    assert ap.mode == Mode.HOLD
    texts = [e.text for e in ap.drain_events()]
    assert texts[0].startswith("MISSION cannot start (no item 5") and texts[1] == "mode HOLD: fallback"


def test_a_refused_activation_leaves_the_mode_in_force():
    ap = autopilot()
    hovering(ap)
    assert ap.mode == Mode.HOLD
    with pytest.raises(ModeError) as exc:
        ap.switch(Mode.MISSION, MissionStart(0))  # there is no mission
    assert ap.mode == Mode.HOLD and exc.value.result != Result.ACCEPTED
    assert ap.handle_command(CommandRequest(Command.MISSION_START, p1=0.0)).result == Result.DENIED


def test_the_manager_answers_commands_from_one_table():
    from controller.autopilot.commander import ask_of
    from controller.autopilot.transitions import TABLE, Ask, State

    assert all(ask_of(CommandRequest(c, p1=float(Mode.HOLD), p6=1.0)) is not None for c in Command)
    assert set(TABLE) == {(s, a) for s in State for a in Ask}
    ap = autopilot()
    reply = ap.handle_command(CommandRequest(Command.DISARM))
    assert reply.result == Result.ACCEPTED and reply.text == "already disarmed"
    events = ap.drain_events()
    assert all(e.severity != Severity.ERROR for e in events)
