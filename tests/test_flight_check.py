"""sitl.runtime.flight_check: the clock's own looks stop a flight where the asker's looks stop it.

The rule against the one ``vtol-sitl fly`` judged by before (a table of
cases); the simulator's clock looking by itself over real zenoh (a
simulator and a controller node on their own sessions, the clock asked from
a third), standing still only where the flight is over and judging with the
controller's status as it changes; and, in the slow tier, a mission flown
with the clock standing at every look and with the clock looking by itself:
the same step, the same record.
"""

from __future__ import annotations

import itertools
import time

import numpy as np
import pytest

from controller.autopilot.manager import Autopilot
from controller.model.enums import Command, Result
from controller.scenario import load_scenario, make_controller
from controller.transport import wire
from controller.transport.bus import BusConfig, open_session, unix_endpoint
from controller.transport.keys import Keys
from controller.transport.node import ControllerNode
from controller.transport.ports import free_tcp_port
from controller.transport.query import ask
from sitl.physics.factory import build_plant
from sitl.report import AIRBORNE_M
from sitl.runtime.flight_check import FlightCheck, flight_over
from sitl.runtime.lockstep import LockstepConfig
from sitl.runtime.node import SimServer


def _old_rule(items, reached, armed, on_ground, altitude, was_airborne):
    """What ``sitl.fly.flight_over`` computed before the rule had a module of its own."""
    on_ground = on_ground or altitude < AIRBORNE_M
    if items and reached >= items - 1 and (on_ground or not armed):
        return True
    return was_airborne and not armed and on_ground


def test_the_rule_is_the_one_fly_judged_by():
    for items, reached, armed, on_ground, alt, flew in itertools.product(
            (0, 1, 35), (-1, 0, 33, 34, 35), (False, True), (False, True), (0.0, 0.005, 0.01, 0.02, 5.0, np.nan),
            (False, True)):
        assert flight_over(items, reached, armed, on_ground, alt, flew) == \
            _old_rule(items, reached, armed, on_ground, alt, flew), (items, reached, armed, on_ground, alt, flew)


def test_looks_every_so_many_steps_up_to_the_final_one():
    c = FlightCheck(start=100, final=1250, every=500, items=3, airborne=False)
    assert c.first() == 600
    assert c.look(600, 5.0, False, 0, True) == 1100  # flying: airborne from here on
    assert c.airborne
    assert c.look(1100, 5.0, False, 1, True) == 1250
    assert c.look(1250, 5.0, False, 1, True) is None and not c.over  # the final step: stand, not over
    assert c.looks == 3
    d = FlightCheck(start=0, final=10_000, every=500, items=3, airborne=True)
    assert d.look(500, 0.0, True, 0, False) is None and d.over  # disarmed on the ground after flying
    with pytest.raises(ValueError):
        FlightCheck(0, 10, 0, 3, False)


# ----------------------------------------------------------------------
# the simulator's clock looking by itself, over zenoh
# ----------------------------------------------------------------------
SC = load_scenario("paper")


@pytest.fixture
def stack(tmp_path):
    """A simulator (clock standing at step 0) and a controller node with an Autopilot on the ground, each
    on its own zenoh session, and a third session that asks."""
    port, cport = free_tcp_port(), free_tcp_port()
    sock = unix_endpoint(tmp_path / "sim.sock")
    keys = Keys(f"fc{port}")
    sessions = [open_session(BusConfig(listen=(f"tcp/127.0.0.1:{port}", sock)))]
    srv = SimServer(sessions[0], keys, build_plant(), LockstepConfig(control_dt=SC.control_dt),
                    quiet=True, paused=True)
    sessions.append(open_session(BusConfig(listen=(f"tcp/127.0.0.1:{cport}",), connect=(sock,))))
    ratio = list(SC.mass_ratios).index(1.0)
    pilot = Autopilot(make_controller(SC, "wang_su_repaired", ratio), SC.nominal(ratio))
    node = ControllerNode(sessions[1], keys, pilot)
    node.start()
    sessions.append(open_session(BusConfig(connect=(f"tcp/127.0.0.1:{port}", f"tcp/127.0.0.1:{cport}"))))
    import threading

    worker = threading.Thread(target=srv.run, daemon=True)
    worker.start()
    stands = []
    on_pause = srv.lockstep.on_pause
    srv.lockstep.on_pause = lambda seq, t, payload: (stands.append(seq), on_pause(seq, t, payload))
    deadline = time.monotonic() + 60
    while not srv.lockstep.paused:
        assert time.monotonic() < deadline, "the clock did not stand at the first state"
        time.sleep(0.01)
    try:
        yield keys, sessions[2], stands, srv
    finally:
        srv.stop()
        worker.join(10)
        node.close()
        srv.close()
        for s in sessions:
            s.close()


def _ask(session, keys, msg, timeout=60.0):
    key = keys.request if isinstance(msg, wire.CommandRequest) else keys.clock
    deadline = time.monotonic() + timeout
    while True:  # asked again while the asker's link to it is not up yet
        q = ask(session, key, msg.encode(), timeout)
        assert q.ready.wait(timeout + 5), "no answer"
        if q.payload is not None or time.monotonic() > deadline:
            break
        time.sleep(0.1)
    assert q.payload is not None, q.error
    return wire.decode(q.payload)


def test_the_clock_looks_by_itself_and_stands_only_where_the_flight_is_over(stack):
    keys, session, stands, srv = stack
    assert stands == [0]
    # never over (nothing reached, never flown): looks at 10, 20, .. 50 and stands at the end only
    r = _ask(session, keys, wire.FlightCheckRequest(50, 10, 3, airborne=False))
    assert isinstance(r, wire.FlightCheckReply) and r.result == Result.ACCEPTED
    assert (r.seq, r.paused, r.over, r.airborne, r.looks) == (50, True, False, False, 5)
    assert stands == [0, 50]
    assert r.t == pytest.approx(50 * SC.control_dt) and r.on_ground
    # had it flown (the asker says so), disarmed on the ground is over at the first look: the controller's
    # status (disarmed) came on the command key, the clock's default being "armed"
    r = _ask(session, keys, wire.FlightCheckRequest(500, 10, 3, airborne=True))
    assert (r.seq, r.over, r.airborne, r.looks) == (60, True, True, 1)
    assert stands == [0, 50, 60]
    # armed while the clock stands: the status goes with the next step's command, and the flight is not over
    assert _ask(session, keys, wire.CommandRequest(Command.ARM)).result == Result.ACCEPTED
    r = _ask(session, keys, wire.FlightCheckRequest(100, 10, 3, airborne=True))
    assert (r.seq, r.over, r.looks) == (100, False, 4)
    assert stands == [0, 50, 60, 100]


def test_a_flight_check_is_refused_or_superseded_in_one_line(stack):
    keys, session, stands, srv = stack
    r = _ask(session, keys, wire.FlightCheckRequest(50, 0, 3))
    assert r.result == Result.INVALID and "every 1 step or more" in r.text and stands == [0]
    q = ask(session, keys.clock, wire.FlightCheckRequest(10**9, 10**8, 3).encode(), 60.0)
    time.sleep(0.2)
    paused = _ask(session, keys, wire.ClockRequest(wire.ClockOp.PAUSE))
    assert isinstance(paused, wire.ClockReply) and paused.paused
    assert q.ready.wait(30) and q.payload is not None
    r = wire.decode(q.payload)
    assert isinstance(r, wire.FlightCheckReply) and r.result == Result.FAILED and "superseded" in r.text


# ----------------------------------------------------------------------
# a whole mission, both ways
# ----------------------------------------------------------------------
@pytest.mark.slow
def test_a_mission_stops_at_the_same_step_with_the_same_record_both_ways(tmp_path):
    from sitl.api import Vehicle
    from sitl.fly import CHECK_EVERY_S, estimate_duration

    out = []
    for k, checked in enumerate((False, True)):
        with Vehicle("missions/spiral-short.waypoints", artifacts=tmp_path / f"v{k}", check_every=CHECK_EVERY_S) as v:
            v.upload_mission()
            v.start_mission()
            limit = 2.0 * estimate_duration(v.mission) + 120.0
            if checked:
                t = v.run_until_flight_over(limit)
            else:
                t = v.run_until(lambda v: v.flight_over(), limit)  # the rule judged here, every check
            out.append((t, v.state.seq, v.was_airborne, v.figures().digest))
    assert out[0] == out[1]
    assert out[0][2] and out[0][1] > 5000
