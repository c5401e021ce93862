"""sitl/sensors/failures.py: PX4's MAV_CMD_INJECT_FAILURE on the simulated sensors and motors, in process.

What is accepted, refused and unsupported (PX4 SITL's matrix, SYS_FAILURE_EN), what each failure does to
the samples the world delivers, and that a failure injected at a given step gives the same flight every run.
The vehicle's responses are in :mod:`test_failures_response` (on the EKF and the autopilot) and
:mod:`test_failures_stack` (over MAVLink on the real processes).
"""

from __future__ import annotations

import numpy as np
import pytest

from controller.model import measurements as M
from controller.model.enums import Result
from controller.model.vehicle import VehicleModel
from sitl.physics.ground import Ground
from sitl.physics.plant import Plant
from sitl.physics.world import World
from sitl.runtime.server import build_plant
from sitl.sensors import failures as F
from sitl.sensors.failures import FailureSettings, Failures, wrong_offset_ned
from sitl.sensors.suite import DEFAULT_HOME, SensorConfig
from link.geodesy import Home

ON = FailureSettings(enabled=1.0)


def world(seed: int = 2) -> World:
    w = World(build_plant(), sensors=SensorConfig(), seed=seed)
    w.failures.settings = ON
    return w


def run(w: World, seconds: float, hook=None) -> list[np.ndarray]:
    """Rest on the ground (0 N) for ``seconds``; a copy of each period's block."""
    out = []
    for _ in range(int(round(seconds / 0.002))):
        if w.failures.pending:
            w.failures.take_effect()
        w.step(0.0, np.zeros(3), 2)
        out.append(w.measurements.copy())
        if hook is not None:
            hook(w)
    return out


def new(blocks, flag) -> list[np.ndarray]:
    return [b for b in blocks if int(b[M.M_FLAGS]) & flag]


def test_px4s_matrix_and_sys_failure_en():
    f = Failures(build_plant(), SensorConfig())
    assert f.check(F.GPS, F.OFF, 0) == (Result.DENIED, "failure injection disabled (SYS_FAILURE_EN 0)")
    f.settings = ON
    for unit, kinds in F.SUPPORTED.items():
        for kind in F.TYPES:
            result, text = f.check(unit, kind, 0)
            assert result == (Result.ACCEPTED if kind in kinds else Result.UNSUPPORTED), (unit, kind, text)
    assert f.check(F.MOTOR, F.OFF, 4)[0] == Result.ACCEPTED and f.check(F.MOTOR, F.OFF, 5)[0] == Result.UNSUPPORTED
    assert f.check(F.GPS, F.OFF, 2) == (Result.UNSUPPORTED, "failure injection: there is no GPS 2")
    for unit in (5, 6, 7, 8, 100, 102, 103, 104, 105, 999):  # flow, VIO, distance, airspeed, battery, ... unknown
        assert f.check(unit, F.OFF, 0)[0] == Result.UNSUPPORTED
    assert f.check(F.MOTOR, F.STUCK, 1) == (Result.UNSUPPORTED, "failure injection: motor stuck is not supported")
    bare = Failures(build_plant())  # no sensors simulated: the motors only
    bare.settings = ON
    assert bare.check(F.GPS, F.OFF, 0)[0] == Result.UNSUPPORTED and bare.check(F.MOTOR, F.OFF, 2)[0] == Result.ACCEPTED
    assert not f.pending and f.apply(F.BARO, F.GARBAGE, 0)[0] == Result.UNSUPPORTED and not f.pending


def test_gps_off_stops_the_samples_and_ok_brings_back_the_very_same_ones():
    a, b = world(), world()
    run(a, 1.0), run(b, 1.0)
    assert b.failures.apply(F.GPS, F.OFF, 0) == (Result.ACCEPTED, "failure: GPS off")
    a_blocks, b_blocks = run(a, 2.0), run(b, 2.0)
    assert len(new(a_blocks, M.NEW_GPS)) == 16 and new(b_blocks, M.NEW_GPS) == []
    b.failures.apply(F.GPS, F.OK, 0)
    a_blocks, b_blocks = run(a, 1.0), run(b, 1.0)
    ga, gb = new(a_blocks, M.NEW_GPS), new(b_blocks, M.NEW_GPS)
    assert len(gb) == 8 and all(np.array_equal(x, y) for x, y in zip(ga, gb))  # the noise went on meanwhile


def test_gps_stuck_repeats_its_last_sample_and_wrong_is_one_degree_off():
    w = world()
    run(w, 1.0)
    held = w.measurements[M.M_GPS:M.M_GPS + M.GPS_SIZE].copy()
    w.failures.apply(F.GPS, F.STUCK, 0)
    got = new(run(w, 1.0), M.NEW_GPS)
    assert len(got) == 8 and all(np.array_equal(b[M.M_GPS:M.M_GPS + M.GPS_SIZE], held) for b in got)
    w.failures.apply(F.GPS, F.WRONG, 1)
    got = new(run(w, 1.0), M.NEW_GPS)
    off = wrong_offset_ned(SensorConfig().home_lat)
    home = Home(*DEFAULT_HOME)
    lat, lon, _ = home.to_geodetic(off[0], off[1], 0.0)  # what a ground station reads in GPS_RAW_INT
    assert lat - home.lat == pytest.approx(1.0, abs=0.03) and lon - home.lon == pytest.approx(1.0, abs=0.03)
    for b in got[1:]:
        np.testing.assert_allclose(b[M.M_GPS + 1:M.M_GPS + 4], off, atol=3.0)  # at rest at home: the offset
        assert b[M.M_GPS] > held[0]


def test_baro_and_mag_off_and_stuck():
    w = world()
    run(w, 0.5)
    w.failures.apply(F.BARO, F.OFF, 0)
    w.failures.apply(F.MAG, F.OFF, 0)
    blocks = run(w, 1.0)
    assert new(blocks, M.NEW_BARO) == [] and new(blocks, M.NEW_MAG) == []
    w.failures.apply(F.BARO, F.STUCK, 0)
    w.failures.apply(F.MAG, F.STUCK, 0)
    blocks = run(w, 1.0)
    baro, mag = new(blocks, M.NEW_BARO), new(blocks, M.NEW_MAG)
    assert len(baro) > 10 and len(mag) > 10
    assert len({b[M.M_BARO + M.B_PRESSURE] for b in baro}) == 1 and len({b[M.M_BARO] for b in baro}) == len(baro)
    assert len({tuple(b[M.M_MAG + 1:M.M_MAG + 4]) for b in mag}) == 1
    w.failures.apply(F.BARO, F.OK, 0)
    w.failures.apply(F.MAG, F.OK, 0)
    blocks = run(w, 0.5)
    assert len({b[M.M_BARO + M.B_PRESSURE] for b in new(blocks, M.NEW_BARO)}) > 5


@pytest.mark.parametrize("unit", [F.ACCEL, F.GYRO])
def test_imu_off_delivers_no_sample_and_stuck_freezes_its_axes(unit):
    w = world()
    run(w, 0.5)
    w.failures.apply(unit, F.OFF, 0)
    assert all(b[M.M_N_IMU] == 0 for b in run(w, 0.2))
    w.failures.apply(unit, F.STUCK, 1)
    rows = np.concatenate([M.imu_rows(b) for b in run(w, 0.2)])
    frozen, moving = (slice(4, 7), slice(1, 4)) if unit == F.ACCEL else (slice(1, 4), slice(4, 7))
    assert len(rows) == 200 and np.ptp(rows[:, frozen], axis=0).max() == 0.0 and np.ptp(rows[:, moving], axis=0).min() > 0
    w.failures.apply(unit, F.OK, 0)
    rows = np.concatenate([M.imu_rows(b) for b in run(w, 0.2)])
    assert np.ptp(rows[:, frozen], axis=0).min() > 0


def test_a_motor_off_loses_its_rotor_and_all_off_drops_the_vehicle():
    from sitl.physics.actuators import motors_failed

    T, tmax = 40.0, 14.0
    assert motors_failed(T, 0.0, 0.0, 0.0, 0b0000, 80.0, tmax) == pytest.approx((T, 0.0, 0.0, 0.0))
    t1 = motors_failed(T, 0.0, 0.0, 0.0, 0b0001, 80.0, tmax)  # motor 1, front right, counter-clockwise
    assert t1[0] == pytest.approx(0.75 * T) and t1[1] > 0 and t1[2] < 0 and t1[3] < 0  # rolls right, noses down, yaws left
    assert motors_failed(T, 1.0, -2.0, 0.5, 0b1111, 80.0, tmax) == (0.0, 0.0, 0.0, 0.0)
    hover = VehicleModel().hover_thrust
    w = World(Plant(VehicleModel(), ground=Ground(), x0=np.array([0, 0, -20.0] + [0] * 9 + [hover, 0, 0, 0])),
              sensors=None)
    w.failures.settings = ON
    w.step(hover, np.zeros(3), 500)
    assert w.x[2] == pytest.approx(-20.0, abs=0.05)
    assert w.failures.apply(F.MOTOR, F.OFF, 0) == (Result.ACCEPTED, "failure: motors off")
    w.failures.take_effect()
    w.step(hover, np.zeros(3), 1000)
    assert w.x[2] > -20.0 + 3.0 and w.plant.motors_off == 0b1111
    w.failures.apply(F.MOTOR, F.OK, 2)
    w.failures.take_effect()
    assert w.plant.motors_off == 0b1101


def test_a_failure_injected_at_a_given_step_gives_the_same_flight_every_run():
    def flight():
        w = world(seed=5)

        def hook(w):
            if w.steps == 1000:
                w.failures.apply(F.GPS, F.WRONG, 0)
                w.failures.apply(F.ACCEL, F.STUCK, 0)
        return run(w, 2.0, hook)

    a, b = flight(), flight()
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
