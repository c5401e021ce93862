"""What the vehicle does after each failure PX4 SITL can inject: the EKF, the failsafe and the autopilot in process.

The world (:mod:`sitl.sensors.failures`), the EKF and the autopilot run in the lockstep's order
(:class:`ekf_sim.EkfSim`); each supported failure unit and type is injected at least once and the vehicle's
response is checked (the samples themselves: :mod:`test_failures`; over MAVLink on the real processes:
:mod:`test_failures_stack`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.math.mrp import to_euler
from controller.model.enums import Command, Mode, Result
from ekf_sim import EkfSim
from sitl.sensors import failures as F

HOLD_ALT = 10.0


def hovering() -> EkfSim:
    return EkfSim(seed=1).hovering(HOLD_ALT)


def never_climbs(sim: EkfSim, since: int = 0) -> None:
    z = np.array(sim.x)[since:, 2]
    assert -z.min() < HOLD_ALT + 0.5, -z.min()


def test_gps_off_for_two_seconds_then_ok_is_ridden_out_and_fusion_resumes():
    sim = hovering()
    assert sim.inject(F.GPS, F.OFF) == (Result.ACCEPTED, "failure: GPS off")
    sim.run(2.0)
    assert sim.ekf.health().since_gnss_pos > 1.5 and sim.ap.mode == Mode.HOLD
    assert sim.inject(F.GPS, F.OK)[0] == Result.ACCEPTED
    sim.run(0.5)
    assert sim.ekf.health().since_gnss_pos < 0.3  # back at once: it was never stopped (7 s)
    sim.run(3.0)
    h = sim.ekf.health()
    assert h.xy_valid and sim.ap.mode == Mode.HOLD and np.linalg.norm(sim.world.x[0:3] - sim.xe[-1][0:3]) < 0.5


def test_gps_stuck_is_no_new_sample_the_position_goes_invalid_and_the_vehicle_descends():
    sim = hovering()
    k = len(sim.t)
    sim.inject(F.GPS, F.STUCK)
    assert sim.run(6.0, until=lambda s: s.ap.mode == Mode.DESCEND)
    t_descend = sim.world.t - sim.t[k]
    assert sim.ekf.config.noaid_timeout_s - 0.3 < t_descend < sim.ekf.config.noaid_timeout_s + 0.5
    assert any("failsafe: global position, local position lost" in text for text in sim.texts)
    sim.run(3.0)
    never_climbs(sim, k)
    assert -sim.world.x[2] < HOLD_ALT - 1.5  # going down at MPC_LAND_SPEED


def test_baro_off_and_stuck_the_gnss_height_carries_on():
    sim = hovering()
    sim.inject(F.BARO, F.OFF)
    sim.run(3.0)
    h = sim.ekf.health()
    assert not h.cs_baro_hgt and h.cs_gps_hgt and h.z_valid and abs(sim.world.x[2] + HOLD_ALT) < 0.5
    sim.inject(F.BARO, F.OK)
    sim.run(1.0)
    assert sim.ekf.health().cs_baro_hgt
    sim.inject(F.BARO, F.STUCK)
    x = sim.world.x
    assert sim.cmd(Command.REPOSITION, p1=-1.0, p2=math.nan, p3=float(x[0]), p4=float(x[1]), p5=-20.0,
                   p6=1.0).result == Result.ACCEPTED
    sim.run(12.0)
    h = sim.ekf.health()
    assert h.cs_baro_fault and not h.cs_baro_hgt and h.z_valid  # failing 5 s while GNSS height works
    assert abs(-sim.world.x[2] - 20.0) < 0.6 and abs(sim.world.x[2] - sim.xe[-1][2]) < 0.5


def test_mag_off_is_flown_on_the_gyro_and_a_stuck_mag_is_rejected_in_a_turn():
    sim = hovering()
    sim.inject(F.MAG, F.OFF)
    sim.run(0.1)  # the samples taken before the failure came are still fused
    t_mag = sim.ekf.stats["t_mag"]
    sim.run(5.0)
    assert sim.ekf.stats["t_mag"] == t_mag and sim.ap.mode == Mode.HOLD
    yaw_err = sim.ekf.error_state(sim.world.x)[8]
    assert abs(math.degrees(yaw_err)) < 2.0
    sim.inject(F.MAG, F.OK)
    sim.run(0.5)
    sim.inject(F.MAG, F.STUCK)
    rejected = sim.ekf.stats["mag_rejected"]
    x = sim.world.x
    assert sim.cmd(Command.REPOSITION, p1=-1.0, p2=math.pi / 2, p3=float(x[0]), p4=float(x[1]), p5=float(x[2]),
                   p6=1.0).result == Result.ACCEPTED
    sim.run(8.0)
    assert sim.ekf.health().mag_test_ratio > 1.0 and sim.ekf.stats["mag_rejected"] > rejected + 20
    yaw = to_euler(np.ascontiguousarray(sim.world.x[6:9]))[2]
    assert abs(math.degrees(yaw) - 90.0) < 10.0 and sim.ap.mode == Mode.HOLD  # the gyro turned it, the EKF knew


def test_accel_off_in_flight_terminates_as_px4_and_the_gyro_off_refuses_a_takeoff():
    sim = hovering()
    k = len(sim.t)
    sim.inject(F.ACCEL, F.OFF)
    assert sim.run(1.5, until=lambda s: s.ap.mode == Mode.DISARMED)
    assert sim.world.t - sim.t[k] < 1.3
    assert any("no IMU sample for 1.0 s): terminate" in text for text in sim.texts), sim.texts[-3:]
    sim.run(1.0)
    never_climbs(sim, k)
    ground = EkfSim(seed=2)
    ground.run(0.1)
    assert ground.cmd(Command.ARM).result == Result.ACCEPTED
    ground.inject(F.GYRO, F.OFF)
    ground.run(1.5)
    r = ground.cmd(Command.TAKEOFF, p1=5.0)  # the commander's mode requirements (PX4: "not available")
    assert r.result == Result.TEMPORARILY_REJECTED and "no valid position" in r.text
    assert "no IMU sample" in ground.ap.failsafes.estimate.why
    ground.inject(F.GYRO, F.OK)
    ground.run(0.5)
    r = ground.cmd(Command.TAKEOFF, p1=5.0)  # PX4's probation: valid again after 1 s of good estimates
    assert r.result == Result.TEMPORARILY_REJECTED
    assert "valid again for less than 1 s" in ground.ap.failsafes.estimate.why
    ground.run(1.0)
    assert ground.cmd(Command.TAKEOFF, p1=5.0).result == Result.ACCEPTED


def test_a_stuck_accelerometer_is_declared_bad_and_the_landing_never_climbs():
    sim = hovering()
    k = len(sim.t)
    sim.inject(F.ACCEL, F.STUCK)
    sim.run(0.5)
    assert sim.cmd(Command.LAND).result == Result.ACCEPTED
    assert sim.run(20.0, until=lambda s: s.ap.mode == Mode.DISARMED)
    # the INS disagrees with GNSS (velocity and position ratios over 1: PX4's navigation test) or the vertical
    # accelerometer is declared bad: either way the landing goes on without the position
    assert "Navigation failure! Land and recalibrate sensors" in sim.texts or any(
        h.fs_bad_acc_vertical for h in sim.health[k:])
    never_climbs(sim, k)
    assert sim.world.touchdowns == 1


def test_a_stuck_gyro_is_caught_by_the_magnetometer_and_the_vehicle_never_climbs():
    sim = hovering()
    k = len(sim.t)
    sim.inject(F.GYRO, F.STUCK)
    sim.run(2.0)
    assert max(h.mag_test_ratio for h in sim.health[k:]) > 1.0
    sim.run(6.0)
    never_climbs(sim, k)
    assert sim.world.on_ground  # PX4 without a second IMU comes down too


@pytest.mark.parametrize("instance", [1, 0])
def test_a_motor_off_brings_the_vehicle_down_and_ok_lets_it_fly_again(instance):
    sim = hovering()
    k = len(sim.t)
    assert sim.inject(F.MOTOR, F.OFF, instance)[1] == ("failure: motor 1 off" if instance else "failure: motors off")
    assert sim.run(5.0, until=lambda s: s.world.on_ground)
    never_climbs(sim, k)
    assert np.linalg.norm(sim.world.x[0:3] - sim.xe[-1][0:3]) < 1.0  # the estimate followed the fall
    if instance == 0:  # down: the land detector's touchdown, COM_DISARM_LAND's disarm
        assert sim.run(5.0, until=lambda s: s.ap.mode == Mode.DISARMED) and "disarmed after landing" in sim.texts
        sim.inject(F.MOTOR, F.OK, 0)
        sim.run(0.1)
        assert sim.world.plant.motors_off == 0 and sim.cmd(Command.ARM).result == Result.ACCEPTED
        assert sim.cmd(Command.TAKEOFF, p1=3.0).result == Result.ACCEPTED
        assert sim.run(10.0, until=lambda s: s.altitude > 2.5)
