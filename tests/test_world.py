"""sitl.physics.world: plant, wind and sensors stepped together; what the IMU measures is what the body does."""

from __future__ import annotations

import numpy as np
import pytest

from controller.math import mrp
from controller.model import measurements as M
from controller.transport import wire
from sitl.physics.disturbances import PaperDisturbance, WindDisturbance
from sitl.physics.plant import Plant
from sitl.physics.wind import DragParams, WindParams
from sitl.physics.world import World
from sitl.sensors.imu import AccelParams, GyroParams, ImuParams
from sitl.sensors.suite import SensorConfig
from sensor_records import MODEL, record, resting_world

QUIET_IMU = ImuParams(GyroParams(noise_density=0.0, bias_random_walk=0.0, turn_on_bias_sigma=0.0),
                      AccelParams(noise_density=0.0, bias_random_walk=0.0, turn_on_bias_sigma=0.0))


def _windy_world(**kw):
    x0 = np.zeros(16)
    x0[2] = -20.0
    x0[9:12] = [0.3, -0.2, 0.1]  # tumbling slowly: the rotation and the drag both show
    x0[12] = MODEL.hover_thrust
    plant = Plant(MODEL, disturbance=WindDisturbance(PaperDisturbance(), DragParams(), MODEL.mass, 488.0),
                  ground=None, x0=x0)
    # a steady wind: smooth in time, so a central difference of the velocity is the acceleration at the sample
    # (turbulence and gusts are held over each plant step: their drag steps a little every millisecond)
    wind = WindParams(mean_ned=(3.0, -2.0, 0.0))
    return World(plant, sensors=SensorConfig(imu=QUIET_IMU, **kw), wind=wind, seed=4)


def test_the_imu_measures_the_bodys_rate_and_specific_force_in_the_wind():
    w = _windy_world()
    n = 800
    xs, rows = [], []
    for _ in range(n):  # one plant step a period: one IMU sample each
        w.step(MODEL.hover_thrust * 1.02, np.array([0.01, -0.02, 0.005]), 1)
        xs.append(w.x)
        rows.append(M.imu_rows(w.measurements)[0].copy())
    xs, rows = np.array(xs), np.array(rows)
    vdot = (xs[2:, 3:6] - xs[:-2, 3:6]) / (2 * w.dt)  # central difference at the sample times
    for k in range(1, n - 1, 37):
        R = mrp.body_to_earth(np.ascontiguousarray(xs[k, 6:9]))
        np.testing.assert_allclose(R @ rows[k, 4:7] + [0.0, 0.0, MODEL.gravity], vdot[k - 1], atol=1e-4)
        np.testing.assert_allclose(rows[k, 1:4], xs[k, 9:12], atol=1e-12)
    assert np.ptp(vdot[:, 0]) > 0.2  # the drag of the wind and the tumble changed the acceleration


def test_at_rest_the_accelerometer_reads_minus_g_and_the_flags_say_what_is_there():
    w = resting_world(SensorConfig(imu=QUIET_IMU, gps=None))
    blocks, _ = record(w, 0.1)
    rows = M.imu_rows(blocks[-1])
    np.testing.assert_allclose(rows[:, 4:7], [[0.0, 0.0, -MODEL.gravity]] * 2, atol=1e-12)
    np.testing.assert_allclose(rows[:, 1:4], 0.0, atol=1e-12)
    flags = blocks[:, M.M_FLAGS].astype(int)
    assert np.all(flags & (M.PRESENT_IMU | M.PRESENT_BARO | M.PRESENT_MAG) == M.PRESENT_IMU | M.PRESENT_BARO
                  | M.PRESENT_MAG)
    assert not np.any(flags & (M.PRESENT_GPS | M.NEW_GPS))
    assert np.sum(flags & M.NEW_MAG > 0) == 5 and np.sum(flags & M.NEW_BARO > 0) == 2  # 50 Hz, 20 Hz over 0.1 s
    assert np.all(blocks[:, M.M_N_IMU] == 2)


def test_the_first_state_carries_the_first_samples():
    w = resting_world(SensorConfig(), seed=1)
    m = wire.SensedStateMsg.decode(w.encode_state(0, w.t, w.x, w.on_ground, w.t_after(2)))
    flags = int(m.meas[M.M_FLAGS])
    assert m.meas[M.M_N_IMU] == 0 and flags & M.NEW_BARO and flags & M.NEW_MAG and not flags & M.NEW_GPS
    assert m.meas[M.M_BARO + M.B_PRESSURE] > 9e4


def test_wind_without_sensors_sends_the_plain_state_and_pushes_the_vehicle():
    x0 = np.zeros(16)
    x0[2] = -20.0
    x0[12] = MODEL.hover_thrust
    plant = Plant(MODEL, disturbance=WindDisturbance(PaperDisturbance(0.0), DragParams(), MODEL.mass), ground=None,
                  x0=x0)
    w = World(plant, wind=WindParams(mean_ned=(0.0, 8.0, 0.0)))
    assert w.encode_state(0, w.t, w.x, False, 0.002)[:4] == wire.StateMsg._HEAD
    for _ in range(500):
        w.step(MODEL.hover_thrust, np.zeros(3), 2)
    assert w.x[4] > 1.0 and abs(w.x[3]) < 1e-9  # blown east
    np.testing.assert_allclose(w.wind_ned, [0.0, 8.0, 0.0])
    with pytest.raises(ValueError, match="WindDisturbance"):
        World(Plant(MODEL, ground=None), wind=WindParams(turbulence="light"))
    with pytest.raises(ValueError, match="non-finite"):
        w.step(np.nan, np.zeros(3), 2)
