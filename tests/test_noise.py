"""sitl.sensors.noise: one seed, one stream per sensor, the same numbers bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from sitl.sensors.noise import STREAMS, NoiseBank
from sitl.sensors.suite import SensorConfig
from sitl.physics.wind import WindParams
from sensor_records import record, resting_world


def test_same_seed_same_bits_other_seed_other_bits():
    a, b, c = NoiseBank(5), NoiseBank(5), NoiseBank(6)
    assert np.array_equal(a.buf, b.buf)
    assert not np.array_equal(a.buf, c.buf)
    # the streams are independent children of one seed: rows differ and barely correlate
    r = np.corrcoef(a.buf)
    assert np.all(np.abs(r[np.triu_indices(len(STREAMS), 1)]) < 0.05)


def test_refill_continues_each_stream_where_it_was():
    bank = NoiseBank(1, size=64, margin=8)
    first = bank.buf[0].copy()
    bank.cursor[0] = 60
    bank.refill()
    assert bank.cursor[0] == 0 and not np.array_equal(first, bank.buf[0])
    ref = np.random.Generator(np.random.PCG64(np.random.SeedSequence(1).spawn(len(STREAMS))[0]))
    np.testing.assert_array_equal(ref.standard_normal(128), np.concatenate([first, bank.buf[0]]))
    assert np.array_equal(bank.cursor[1:], np.zeros(len(STREAMS) - 1))  # the others untouched
    with pytest.raises(ValueError):
        NoiseBank(-1)


def test_a_world_with_the_same_seed_repeats_bit_for_bit():
    def run(seed):
        from sitl.physics.disturbances import WindDisturbance, NoDisturbance
        from sitl.physics.plant import Plant
        from sitl.physics.wind import DragParams
        from sitl.physics.world import World
        from sensor_records import MODEL

        x0 = np.zeros(16)
        x0[2] = -10.0
        x0[12] = MODEL.hover_thrust
        plant = Plant(MODEL, disturbance=WindDisturbance(NoDisturbance(), DragParams(), MODEL.mass), ground=None, x0=x0)
        w = World(plant, sensors=SensorConfig(), wind=WindParams(turbulence="moderate"), seed=seed)
        return record(w, 3.0, thrust=MODEL.hover_thrust)

    (b1, x1), (b2, x2), (b3, _) = run(9), run(9), run(10)
    assert np.array_equal(b1, b2) and np.array_equal(x1, x2)
    assert not np.array_equal(b1, b3)


def test_sensors_leave_the_plant_alone():
    """The same plant with and without sensors flies the same trajectory (sensors only read it)."""
    from sitl.physics.world import World

    blocks, xs = record(resting_world(SensorConfig(), seed=1, x0=np.r_[np.zeros(12), 39.0, np.zeros(3)],
                                      ground=False), 1.0, thrust=40.0)
    w = resting_world(SensorConfig(imu=None, mag=None, baro=None, gps=None), x0=np.r_[np.zeros(12), 39.0, np.zeros(3)],
                      ground=False)
    assert isinstance(w, World)
    _, xs2 = record(w, 1.0, thrust=40.0)
    assert np.array_equal(xs, xs2)
