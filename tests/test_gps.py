"""sitl.sensors.gps through the World: rate, latency, noise, fix and satellites, outages on demand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.model import measurements as M
from sitl.sensors.gps import GpsParams
from sitl.sensors.suite import SensorConfig
from sensor_records import new_samples, record, resting_world


def test_rate_latency_noise_fix():
    cfg = SensorConfig(mag=None, baro=None)
    w = resting_world(cfg, seed=7)
    blocks, _ = record(w, 200.0)
    sel = (blocks[:, M.M_FLAGS].astype(int) & M.NEW_GPS) != 0
    s = blocks[sel, M.M_GPS:M.M_GPS + M.GPS_SIZE]
    delivered = (np.nonzero(sel)[0] + 1) * 0.002  # the end of the period that delivered it
    p = GpsParams()
    assert len(s) == pytest.approx(200.0 * p.rate_hz, abs=2)  # 8 Hz
    np.testing.assert_allclose(np.diff(s[:, 0]), 1.0 / p.rate_hz, atol=1e-9)
    lat = delivered - s[:, 0]
    assert lat.min() >= p.latency - 1e-9 and lat.max() <= p.latency + 0.002 + 1e-9  # within one control period
    sd_pos = s[:, 1:4].std(axis=0)
    sd_vel = s[:, 4:7].std(axis=0)
    print(f"\nGPS position sd {sd_pos.round(3).tolist()} m (parameters {p.noise_h}, {p.noise_h}, {p.noise_v}), "
          f"velocity sd {sd_vel.round(3).tolist()} m/s (parameters {p.vel_noise})")
    np.testing.assert_allclose(sd_pos, [p.noise_h, p.noise_h, p.noise_v], rtol=0.05)
    np.testing.assert_allclose(sd_vel, p.vel_noise, rtol=0.05)
    np.testing.assert_allclose(s[:, 1:7].mean(axis=0), 0.0, atol=0.03)
    assert np.all(s[:, M.G_FIX] == M.GPS_FIX_3D) and np.all(s[:, M.G_SATS] == 10)
    np.testing.assert_allclose(s[0, M.G_EPH:M.G_VDOP + 1], [p.eph, p.epv, p.hdop, p.vdop])


def test_outage_given_and_on_demand():
    cfg = SensorConfig(mag=None, baro=None, imu=None, gps=GpsParams(outages=((2.0, 1.0),)))
    w = resting_world(cfg)
    w.gps_outage(5.0, 0.5)
    blocks, _ = record(w, 8.0)
    s = new_samples(blocks, M.NEW_GPS, M.M_GPS, M.GPS_SIZE)
    out = ((s[:, 0] >= 2.0) & (s[:, 0] < 3.0)) | ((s[:, 0] >= 5.0) & (s[:, 0] < 5.5))
    assert out.sum() == 8 + 4
    assert np.all(s[out, M.G_FIX] == M.GPS_FIX_NONE) and np.all(s[out, M.G_SATS] == 0)
    assert np.all(s[out, M.G_EPH] == 100.0) and np.all(s[out, 1:7] == 0.0)
    assert np.all(s[~out, M.G_FIX] == M.GPS_FIX_3D)


def test_correlated_error_when_asked():
    p = GpsParams(noise_h=0.0, noise_v=0.0, bias_sigma_h=1.0, bias_sigma_v=2.0, bias_correlation_time=5.0)
    blocks, _ = record(resting_world(SensorConfig(mag=None, baro=None, imu=None, gps=p), seed=2), 1000.0)
    s = new_samples(blocks, M.NEW_GPS, M.M_GPS, M.GPS_SIZE)
    np.testing.assert_allclose(s[:, 1:4].std(axis=0), [1.0, 1.0, 2.0], rtol=0.15)
    lag = int(5.0 * p.rate_hz)  # one correlation time: correlation e^-1
    c = np.corrcoef(s[:-lag, 1], s[lag:, 1])[0, 1]
    assert c == pytest.approx(math.exp(-1.0), abs=0.1)


@pytest.mark.parametrize("kw,field", [({"rate_hz": 0.0}, "rate_hz"), ({"noise_h": -0.1}, "noise_h"),
                                      ({"latency": math.nan}, "latency"), ({"satellites": 3.5}, "satellites"),
                                      ({"vel_noise": (0.1, -1.0, 0.1)}, "vel_noise"),
                                      ({"outages": ((1.0, -2.0),)}, "outages"), ({"latency": 20.0}, "latency")])
def test_bad_parameters_are_refused_by_name(kw, field):
    with pytest.raises(ValueError, match=f"GpsParams.{field}"):
        GpsParams(**kw)
