"""The geofence and battery failsafes on the three real processes, driven over MAVLink.

Each vehicle is a stepped :class:`sitl.api.Vehicle` (lockstep, the clock
under the test's control), so the flights are deterministic and run at full
speed; the ground station is its pymavlink :attr:`~sitl.api.Vehicle.gcs`.
"""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as M

from controller.model.enums import Mode
from link.mission.item import Item
from sitl.api import Vehicle, landed
from sitl.physics.battery import BatterySettings

pytestmark = pytest.mark.slow

FENCE, ACCEPTED = M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_ACCEPTED
VELOCITY_ONLY = 0b0000_1101_1100_0111  # PX4's velocity setpoint: position, acceleration, yaw rate ignored


def _box(v: Vehicle, half: float) -> list[Item]:
    corners = ((-half, -half), (-half, half), (half, half), (half, -half))
    return [Item(M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, M.MAV_FRAME_GLOBAL, (4, 0, 0, 0),
                 *v.home.to_geodetic(n, e, 0.0)[:2], 0.0, 0) for n, e in corners]


def _set(v: Vehicle, name: str, value: float) -> None:
    assert v.gcs.param_set(name, value).param_value == pytest.approx(value), name


def _hovering(v: Vehicle, altitude: float) -> None:
    assert v.gcs.arm().result == M.MAV_RESULT_ACCEPTED
    assert v.gcs.takeoff(altitude).result == M.MAV_RESULT_ACCEPTED  # (relative here; the client adds home AMSL)
    v.run_until(lambda v: abs(v.state.altitude_m - altitude) < 0.2 and v.status.mode == Mode.HOLD, sim_timeout=40)


def test_an_offboard_stream_out_of_the_fence_returns_home_with_gf_action_return():
    with Vehicle() as v:
        g = v.gcs
        for name, value in (("GF_ACTION", 3.0), ("RTL_RETURN_ALT", 8.0)):
            _set(v, name, value)
        assert g.upload(_box(v, 30.0), mission_type=FENCE).type == ACCEPTED
        _hovering(v, 5.0)
        mark = g.seen.texts_heard
        for k in range(200):  # 4 m/s east, streamed at 10 Hz of simulated time
            g.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, VELOCITY_ONLY,
                                                     0, 0, 0, 0.0, 4.0, 0.0, 0, 0, 0, 0, 0)
            if k == 3:  # setpoints already streaming, as PX4 wants them before the switch
                assert g.set_mode(6, 0).result == M.MAV_RESULT_ACCEPTED
            v.run_for(0.1)
            if k > 3 and v.status.mode != Mode.OFFBOARD:
                break
        s = v.state
        assert v.status.mode == Mode.RTL and 30.0 < s.pos_ned[1] < 35.0, (v.status.mode, s.pos_ned)
        assert g.wait_text("geofence breached", 3.0, since=mark) is not None
        v.run_until(landed, sim_timeout=120)
        assert math.hypot(*v.state.pos_ned[:2]) < 1.0


def test_a_goto_out_of_the_fence_is_refused_and_the_vehicle_holds():
    with Vehicle() as v:
        g = v.gcs
        assert g.upload(_box(v, 30.0), mission_type=FENCE).type == ACCEPTED
        _hovering(v, 5.0)
        lat, lon, alt = v.home.to_geodetic(60.0, 0.0, -5.0)
        mark = g.seen.texts_heard
        ack = g.command_int(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, math.nan, frame=M.MAV_FRAME_GLOBAL,
                            x=round(lat * 1e7), y=round(lon * 1e7), z=alt)
        # refused up front (the change-mode form: PX4's commander says TEMPORARILY_REJECTED for a mode it cannot take)
        assert ack.result in (M.MAV_RESULT_DENIED, M.MAV_RESULT_TEMPORARILY_REJECTED)
        assert g.wait_text("geofence", 3.0, since=mark) is not None
        before = v.state.pos_ned
        after = v.run_for(3.0).pos_ned
        assert math.dist(before, after) < 0.2 and v.status.mode == Mode.HOLD


def test_a_draining_battery_warns_low_returns_at_critical_and_lands_at_emergency():
    with Vehicle() as v:
        g = v.gcs
        for name, value in (("SIM_BAT_DRAIN", 120.0), ("SIM_BAT_MIN_PCT", 0.0), ("COM_LOW_BAT_ACT", 3.0),
                            ("RTL_RETURN_ALT", 8.0)):
            _set(v, name, value)
        _hovering(v, 5.0)
        mark = g.seen.texts_heard
        v.run_until(lambda v: v.status.mode == Mode.RTL, sim_timeout=130)
        texts = " | ".join(list(g.seen.statustext)[-(g.seen.texts_heard - mark):]).lower()
        assert "battery low" in texts and "critical" in texts, texts
        v.run_until(lambda v: v.status.mode == Mode.LAND, sim_timeout=30)  # emergency: land where it is
        v.run_until(landed, sim_timeout=60)
        st = g.wait("BATTERY_STATUS", 3.0)
        assert st is not None and st.charge_state in (M.MAV_BATTERY_CHARGE_STATE_CRITICAL,
                                                      M.MAV_BATTERY_CHARGE_STATE_EMERGENCY)


def test_the_current_reported_in_a_hover_is_the_models_power_over_the_voltage():
    with Vehicle() as v:
        _hovering(v, 5.0)
        v.run_for(5.0)  # settled; the clock stands while the ground station reads
        s = v.state
        st = v.gcs.wait("BATTERY_STATUS", 3.0)
        sys_status = v.gcs.wait("SYS_STATUS", 3.0)
        b = BatterySettings()
        volts = sys_status.voltage_battery / 1000.0
        expected = b.shaft_power(s.thrust_n) / b.efficiency / volts + b.avionics_a  # P = V I (motors) + avionics
        measured = st.current_battery / 100.0
        print(f"hover: {measured:.2f} A reported, {expected:.2f} A from the model at {s.thrust_n:.2f} N and {volts:.2f} V")
        assert measured == pytest.approx(expected, rel=0.05), (measured, expected)
        assert sys_status.current_battery == st.current_battery
