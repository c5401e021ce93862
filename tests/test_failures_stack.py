"""MAV_CMD_INJECT_FAILURE over MAVLink on the three real processes: refused, routed, and the failsafe it triggers.

Each vehicle is a stepped :class:`sitl.api.Vehicle` on the EKF and the simulated sensors (the clock under
the test's control: deterministic, at full speed); the ground station is its pymavlink
:attr:`~sitl.api.Vehicle.gcs`. The command goes link -> simulator (``Keys.sim_params``) as a
``FailureRequest``; ``SYS_FAILURE_EN`` is the simulator's parameter. A GPS lost or made wrong while holding
20 m up invalidates the position within PX4's timeouts, is said, and the vehicle descends and lands without
ever climbing.
"""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as M

from controller.model.enums import Mode
from sitl.api import Vehicle, landed

pytestmark = pytest.mark.slow

INJECT = M.MAV_CMD_INJECT_FAILURE
GPS, BARO, MOTOR = M.FAILURE_UNIT_SENSOR_GPS, M.FAILURE_UNIT_SENSOR_BARO, M.FAILURE_UNIT_SYSTEM_MOTOR
HOLD_ALT = 20.0
NOAID_TOUT_S = 5.0  # PX4 EKF2_NOAID_TOUT


def ekf_vehicle() -> Vehicle:
    return Vehicle(estimator="ekf", sensors=True, seed=4)


def enable(v: Vehicle) -> None:
    assert v.gcs.param_set("SYS_FAILURE_EN", 1.0).param_value == 1.0


def hover(v: Vehicle) -> None:
    assert v.gcs.arm().result == M.MAV_RESULT_ACCEPTED
    assert v.gcs.takeoff(HOLD_ALT).result == M.MAV_RESULT_ACCEPTED
    v.run_until(lambda v: abs(v.state.altitude_m - HOLD_ALT) < 0.3 and v.status.mode == Mode.HOLD, sim_timeout=60)
    v.run_for(2.0)


def test_refused_while_sys_failure_en_is_0_then_routed_to_the_simulator():
    with ekf_vehicle() as v:
        g = v.gcs
        mark = g.seen.texts_heard
        ack = g.command_long(INJECT, GPS, M.FAILURE_TYPE_OFF, 0)
        assert ack.result == M.MAV_RESULT_DENIED  # PX4's MAVLink receiver, SYS_FAILURE_EN 0
        assert g.wait_text("SYS_FAILURE_EN 0", 3.0, since=mark) is not None
        fused = v.run_for(2.0)
        assert g.param_set("SYS_FAILURE_EN", 5.0).param_value == 0.0  # out of bounds: refused, unchanged
        enable(v)
        for unit, kind, instance in ((GPS, M.FAILURE_TYPE_GARBAGE, 0), (BARO, M.FAILURE_TYPE_SLOW, 0),
                                     (M.FAILURE_UNIT_SENSOR_MAG, M.FAILURE_TYPE_DELAYED, 0),
                                     (M.FAILURE_UNIT_SENSOR_ACCEL, M.FAILURE_TYPE_INTERMITTENT, 0),
                                     (MOTOR, M.FAILURE_TYPE_STUCK, 1), (MOTOR, M.FAILURE_TYPE_OFF, 9),
                                     (M.FAILURE_UNIT_SENSOR_AIRSPEED, M.FAILURE_TYPE_OFF, 0),
                                     (M.FAILURE_UNIT_SENSOR_GYRO, M.FAILURE_TYPE_OFF, 2)):
            assert g.command_long(INJECT, unit, kind, instance).result == M.MAV_RESULT_UNSUPPORTED, (unit, kind)
        mark = g.seen.texts_heard
        assert g.command_long(INJECT, BARO, M.FAILURE_TYPE_STUCK, 0).result == M.MAV_RESULT_ACCEPTED
        v.run_for(1.0)
        assert g.wait_text("sim: failure: baro stuck (at t = ", 3.0, since=mark) is not None
        pressures = set()
        for _ in range(4):
            v.run_for(0.5)
            msg = g.wait("SCALED_PRESSURE", 3.0)
            pressures.add(msg.press_abs)
        assert len(pressures) == 1  # frozen, while it moved before
        assert g.command_long(INJECT, BARO, M.FAILURE_TYPE_OK, 0).result == M.MAV_RESULT_ACCEPTED
        assert v.status.mode == Mode.DISARMED and fused.altitude_m == pytest.approx(0.0, abs=0.05)  # nothing else moved


@pytest.mark.parametrize("kind", [M.FAILURE_TYPE_OFF, M.FAILURE_TYPE_WRONG])
def test_a_gps_lost_or_wrong_while_holding_descends_and_lands_never_climbing(kind):
    with ekf_vehicle() as v:
        g = v.gcs
        enable(v)
        hover(v)
        mark = g.seen.texts_heard
        assert g.command_long(INJECT, GPS, kind, 0).result == M.MAV_RESULT_ACCEPTED
        t0 = v.t
        highest = 0.0

        def watch(v) -> bool:
            nonlocal highest
            highest = max(highest, v.state.altitude_m)
            return v.status.mode == Mode.DESCEND

        v.run_until(watch, sim_timeout=NOAID_TOUT_S + 1.0)
        t_failsafe = v.t - t0
        assert t_failsafe <= NOAID_TOUT_S + 0.5, t_failsafe  # EKF2_NOAID_TOUT, checked every 0.1 s
        text = g.wait_text("failsafe: ", 3.0, since=mark)
        # off: nothing fused for EKF2_NOAID_TOUT, straight to DESCEND; wrong: its accuracy is lost first
        # (COM_POS_FS_EPH), LAND on the relaxed position, DESCEND once that times out too
        first = ": descend" if kind == M.FAILURE_TYPE_OFF else ": land"
        assert text is not None and "position" in text and text.endswith(first), text
        text = g.wait_text(": descend", 3.0, since=mark)
        assert text is not None and text.startswith("failsafe: ") and "position" in text, text
        assert g.wait_text("sim: failure: GPS " + ("off" if kind == M.FAILURE_TYPE_OFF else "wrong"), 3.0,
                           since=mark) is not None
        assert g.wait("HEARTBEAT", 3.0).custom_mode >> 16 & 0xFF == 4  # AUTO (.LAND, PX4's DESCEND)
        def down(v) -> bool:
            watch(v)
            return landed(v)

        v.run_until(down, sim_timeout=60.0)
        assert highest < HOLD_ALT + 0.5, highest
        assert v.state.altitude_m == pytest.approx(0.0, abs=0.05) and v.status.mode in (Mode.ARMED, Mode.DISARMED)
