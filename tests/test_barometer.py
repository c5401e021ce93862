"""sitl.sensors.barometer through the World: ISA pressure at the home altitude, noise, drift, rate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.model import atmosphere
from controller.model import measurements as M
from sitl.sensors.barometer import BaroParams
from sitl.sensors.suite import SensorConfig
from sensor_records import new_samples, record, resting_world


def test_pressure_noise_and_rate_at_home():
    cfg = SensorConfig(gps=None, mag=None)
    blocks, _ = record(resting_world(cfg, seed=5), 150.0)
    s = new_samples(blocks, M.NEW_BARO, M.M_BARO, M.BARO_SIZE)
    assert len(s) == pytest.approx(150.0 * 20.0, abs=2)  # 20 Hz
    np.testing.assert_allclose(np.diff(s[:, 0]), 0.05, atol=1e-9)
    p_home = atmosphere.pressure(488.0)
    assert s[:, 1].mean() == pytest.approx(p_home, abs=0.1)
    print(f"\nbarometer noise sd {s[:, 1].std():.3f} Pa, parameter {BaroParams().noise_sigma} Pa")
    assert s[:, 1].std() == pytest.approx(BaroParams().noise_sigma, rel=0.05)
    assert s[0, 2] == pytest.approx(atmosphere.temperature(488.0) - 273.15)


def test_drift_offset_and_altitude():
    cfg = SensorConfig(gps=None, mag=None, imu=None, home_alt=100.0,
                       baro=BaroParams(noise_sigma=0.0, drift_rate=0.5, offset=-20.0))
    x0 = np.zeros(16)
    x0[2] = -50.0  # 50 m above home, hovering thrust not needed: free fall is slow over 0.1 s
    w = resting_world(cfg, x0=x0, ground=False)
    blocks, xs = record(w, 10.0, thrust=w.plant.model.hover_thrust)
    s = new_samples(blocks, M.NEW_BARO, M.M_BARO, M.BARO_SIZE)
    k = -1
    alt = 100.0 - xs[np.searchsorted(np.arange(1, len(xs) + 1) * 0.002, s[k, 0] - 1e-9), 2]
    assert s[k, 1] == pytest.approx(atmosphere.pressure(alt) - 20.0 + 0.5 * s[k, 0], abs=0.05)
    assert atmosphere.pressure_altitude(atmosphere.pressure(150.0)) == pytest.approx(150.0, abs=1e-9)


@pytest.mark.parametrize("field,value", [("noise_sigma", -1.0), ("rate_hz", 0.0), ("drift_random_walk", math.nan),
                                         ("offset", math.inf)])
def test_bad_parameters_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=f"BaroParams.{field}"):
        BaroParams(**{field: value})
