"""sitl.sensors.magnetometer through the World: the dipole field in body axes, offset, noise, rate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.model import measurements as M
from controller.model.geomagnetic import declination_inclination, dipole_field_ned
from sitl.sensors.magnetometer import MagParams
from sitl.sensors.suite import SensorConfig
from sensor_records import new_samples, record, resting_world


def test_field_noise_offset_and_rate():
    cfg = SensorConfig(mag=MagParams(offset=(0.05, -0.02, 0.0)), gps=None, baro=None)
    blocks, _ = record(resting_world(cfg, seed=3), 100.0)
    s = new_samples(blocks, M.NEW_MAG, M.M_MAG, M.MAG_SIZE)
    assert len(s) == pytest.approx(100.0 * 50.0, abs=2)  # 50 Hz
    np.testing.assert_allclose(np.diff(s[:, 0]), 0.02, atol=1e-9)
    field = dipole_field_ned(cfg.home_lat, cfg.home_lon)  # level, heading north: body axes = NED
    np.testing.assert_allclose(s[:, 1:4].mean(axis=0), field + [0.05, -0.02, 0.0], atol=1e-3)
    sd = s[:, 1:4].std(axis=0)
    print(f"\nmagnetometer noise sd {sd.round(4).tolist()} gauss, parameters {MagParams().noise_sigma}")
    np.testing.assert_allclose(sd, MagParams().noise_sigma, rtol=0.05)


def test_rotated_vehicle_sees_the_field_in_its_own_axes():
    x0 = np.zeros(16)
    x0[6:9] = [0.0, 0.0, math.tan(math.radians(90.0) / 4)]  # yawed 90 deg: body x points east
    cfg = SensorConfig(mag=MagParams(noise_sigma=(0.0, 0.0, 0.0)), gps=None, baro=None, imu=None)
    w = resting_world(cfg, x0=x0)
    blocks, _ = record(w, 0.1)
    m = new_samples(blocks, M.NEW_MAG, M.M_MAG, M.MAG_SIZE)[-1, 1:4]
    f = dipole_field_ned(cfg.home_lat, cfg.home_lon)
    np.testing.assert_allclose(m, [f[1], -f[0], f[2]], atol=1e-12)


def test_dipole_at_home():
    f = dipole_field_ned(47.397742, 8.545594)  # Zurich, where the reference values are
    dec, inc = declination_inclination(f)
    assert np.linalg.norm(f) == pytest.approx(0.486, abs=0.002)  # gauss
    assert math.degrees(inc) == pytest.approx(65.8, abs=0.2) and math.degrees(dec) == pytest.approx(-14.0, abs=0.2)
    with pytest.raises(ValueError):
        dipole_field_ned(math.nan, 0.0)


@pytest.mark.parametrize("field,value", [("rate_hz", 0.0), ("rate_hz", math.nan), ("noise_sigma", (0.1, -0.1, 0.1)),
                                         ("offset", (math.inf, 0.0, 0.0))])
def test_bad_parameters_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=f"MagParams.{field}"):
        MagParams(**{field: value})
