"""EXTENDED_SYS_STATE's landed state follows the land detector, as PX4's does, and disarm follows it."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as M

from controller.model.enums import Mode
from sitl.api import Vehicle


def test_a_takeoff_right_after_start_on_the_ekf_climbs_through_the_hop_of_arming():
    """MAVSDK's order within a second of start: arm, takeoff. The estimate then sits 2 cm below the ground, the
    vehicle hops 2 cm on arming and settles while the climb starts: told to climb, that contact is no touchdown."""
    with Vehicle(estimator="ekf", sensors=True, seed=1) as v:
        g = v.gcs
        v.run_for(0.5)
        assert g.param_set("MIS_TAKEOFF_ALT", 10.0).param_value == 10.0
        assert g.arm().result == M.MAV_RESULT_ACCEPTED
        assert g.takeoff().result == M.MAV_RESULT_ACCEPTED
        v.run_for(1.5)
        hop = v.record()
        assert -hop["pos_d"].min() > 0.005 and v.state.on_ground  # it hopped and came back down
        v.run_until(lambda v: v.status.mode == Mode.HOLD, sim_timeout=30)
        assert abs(v.state.altitude_m - 10.0) < 0.5 and v.status.armed
        assert not any(e.text == "touchdown" for e in v.events)


def test_on_ground_is_said_when_the_touchdown_is_confirmed_and_a_disarm_then_is_accepted():
    with Vehicle() as v:
        g = v.gcs
        assert g.param_set("COM_DISARM_LAND", -1.0).param_value == -1.0  # no auto-disarm: the ground disarms
        assert g.arm().result == M.MAV_RESULT_ACCEPTED
        assert g.takeoff(3.0).result == M.MAV_RESULT_ACCEPTED
        v.run_until(lambda v: v.status.mode == Mode.HOLD and abs(v.state.altitude_m - 3.0) < 0.2, sim_timeout=30)
        # EXTENDED_SYS_STATE streams at 1 Hz of the wall clock, the clock standing in HOLD: IN_AIR comes
        g.drain()
        m = g.wait("EXTENDED_SYS_STATE", 5.0, lambda m: m.landed_state == M.MAV_LANDED_STATE_IN_AIR)
        assert m is not None, f"landed state {g.seen.landed_state}, not IN_AIR, in HOLD 3 m up"
        assert g.land().result == M.MAV_RESULT_ACCEPTED
        contact = False
        for _ in range(400):  # 40 s of simulated time, in 0.1 s slices
            v.run_for(0.1)
            g.drain()
            if v.state.on_ground and v.status.mode == Mode.LAND:
                contact = True  # touching, not yet confirmed: PX4 says LANDING, and refuses a disarm
                assert g.seen.landed_state != M.MAV_LANDED_STATE_ON_GROUND
            if g.seen.landed_state == M.MAV_LANDED_STATE_ON_GROUND:
                break
        assert contact and g.seen.landed_state == M.MAV_LANDED_STATE_ON_GROUND
        assert g.disarm().result == M.MAV_RESULT_ACCEPTED  # what MAVSDK's land-then-disarm does
        v.run_for(0.2)
        assert not v.status.armed
