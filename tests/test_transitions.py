"""controller/autopilot/transitions.py: every (state, ask) cell walked, its answer and the mode flown compared.

In process (the Autopilot and the plant in one loop) every cell of every
state; over MAVLink on a stepped vehicle (``tests/transition_walk.py``'s
MAVLink driver) every cell in ``-m soak`` and a set that sends every ask and
reaches every state in the suite.
"""

from __future__ import annotations

import pytest

from controller.autopilot.transitions import DEPARTURES, IN_AIR, TABLE, Ask, Do, State, markdown
from transition_walk import RECIPES, InProcess, report, walk_state


def test_every_cell_is_written_down_and_rendered():
    assert set(TABLE) == {(s, a) for s in State for a in Ask}
    text = markdown()
    for s in State:
        assert s.value in text
    assert all("departure" in d for d in DEPARTURES) and DEPARTURES


def test_in_the_air_a_disarm_is_refused_and_a_force_disarm_kills():
    for s in IN_AIR:
        assert not TABLE[s, Ask.DISARM].accepted
        assert TABLE[s, Ask.FORCE_DISARM].do == Do.KILL


WALKED = [s for s in State if s in RECIPES]


@pytest.mark.slow
@pytest.mark.parametrize("state", WALKED, ids=lambda s: s.name)
def test_every_cell_in_process(state):
    problems = report(walk_state(InProcess, state))
    assert problems == []


def _mavlink():
    from transition_walk import OverMavlink

    return OverMavlink(estimator="truth")


@pytest.mark.soak
@pytest.mark.parametrize("state", WALKED, ids=lambda s: s.name)
def test_every_cell_over_mavlink(state):
    problems = report(walk_state(_mavlink, state))
    assert problems == []
