"""sitl.sensors.imu: the gyro's and accelerometer's noise statistics match their parameters; bad parameters refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.sensors.allan import model_avar, overlapping_adev
from sitl.sensors.imu import AccelParams, GyroParams, ImuParams, imu_sample, imu_static_record, pack_imu

RECORD_S = 3000.0  # s of a static record at 1 kHz (about 4 s to make)


@pytest.fixture(scope="module")
def record():
    return imu_static_record(ImuParams(), RECORD_S, seed=11, block_s=1.0)


@pytest.mark.parametrize("sensor,cols", [("gyro", slice(1, 4)), ("accel", slice(4, 7))])
def test_allan_deviation_matches_the_parameters_within_10_percent(record, sensor, cols):
    raw, means = record
    p = getattr(ImuParams(), sensor)
    # short averaging times from the raw 1 kHz samples, long ones from the 1 s block means
    taus_short = np.array([1, 10, 100, 1000])
    taus_long = np.array([3, 10, 30])
    ad_short = overlapping_adev(raw[:, cols], 0.001, taus_short)
    ad_long = overlapping_adev(means[:, cols.start - 1:cols.stop - 1], 1.0, taus_long)
    tau = np.concatenate([taus_short * 0.001, taus_long * 1.0])
    measured = np.sqrt(np.mean(np.vstack([ad_short, ad_long]) ** 2, axis=1))  # the three axes' mean variance
    expected = np.sqrt(model_avar(tau, p.noise_density, p.bias_random_walk, p.bias_correlation_time))
    ratio = measured / expected
    print(f"\n{sensor} Allan deviation / model at tau = {tau.tolist()} s: {np.round(ratio, 3).tolist()}")
    assert np.all(np.abs(ratio - 1.0) < 0.10), ratio
    # the white-noise part alone: successive samples differ by sqrt(2) noise densities over sqrt(dt)
    assert np.std(np.diff(raw[:, cols], axis=0)) / math.sqrt(2.0) == pytest.approx(
        p.noise_density / math.sqrt(0.001), rel=0.02)


def test_bias_instability_shows_at_long_averaging_times(record):
    """Without the bias random walk the deviation at 30 s would be 4x smaller: the test above sees it."""
    g = GyroParams()
    white_only = math.sqrt(model_avar(np.array([30.0]), g.noise_density)[0])
    full = math.sqrt(model_avar(np.array([30.0]), g.noise_density, g.bias_random_walk, g.bias_correlation_time)[0])
    assert full > 3.0 * white_only


def test_turn_on_bias_scale_misalignment_and_saturation():
    rng = np.random.default_rng(0)
    quiet = GyroParams(noise_density=0.0, bias_random_walk=0.0, turn_on_bias_sigma=0.0,
                       scale_factor=(0.01, -0.02, 0.0), misalignment=(0.0, 0.0, 0.001), full_scale=2.0)
    qa = AccelParams(noise_density=0.0, bias_random_walk=0.0, turn_on_bias_sigma=0.0)
    prm, st = pack_imu(ImuParams(quiet, qa), 0.001, rng)
    out = np.zeros(7)
    imu_sample(prm, st, np.zeros(12), 0, 1.0, 1.0, 0.5, 0.0, 0.0, 0.0, -9.81, out, 0)
    # M = diag(1 + s) (I - [m x]) with m = (0, 0, 0.001): x gets +0.001 y, y gets -0.001 x
    assert out[1] == pytest.approx(1.01 * (1.0 + 0.001 * 0.5))
    assert out[2] == pytest.approx(0.98 * (0.5 - 0.001 * 1.0))
    np.testing.assert_allclose(out[4:7], [0.0, 0.0, -9.81])
    imu_sample(prm, st, np.zeros(12), 0, 1.001, 5.0, -5.0, 0.0, 0.0, 0.0, -9.81, out, 0)
    assert out[1] == 2.0 and out[2] == -2.0  # full scale
    # turn-on biases: drawn once, N(0, sigma^2) per axis across many vehicles
    draws = np.array([pack_imu(ImuParams(), 0.001, np.random.default_rng(s))[1][6:12] for s in range(2000)])
    np.testing.assert_allclose(draws[:, :3].std(axis=0), GyroParams().turn_on_bias_sigma, rtol=0.1)
    np.testing.assert_allclose(draws[:, 3:].std(axis=0), AccelParams().turn_on_bias_sigma, rtol=0.1)


@pytest.mark.parametrize("cls,field,value", [
    (GyroParams, "noise_density", math.nan), (GyroParams, "bias_random_walk", -1e-5),
    (GyroParams, "turn_on_bias_sigma", math.inf), (GyroParams, "full_scale", 0.0),
    (AccelParams, "noise_density", -0.1), (AccelParams, "bias_correlation_time", math.nan),
    (AccelParams, "scale_factor", (0.0, math.nan, 0.0)),
])
def test_bad_parameters_are_refused_by_name(cls, field, value):
    with pytest.raises(ValueError, match=f"{cls.__name__}.{field}"):
        cls(**{field: value})


def test_defaults_are_px4s():
    g, a = GyroParams(), AccelParams()
    assert (g.noise_density, g.bias_random_walk, g.bias_correlation_time, g.turn_on_bias_sigma) == (
        1.8665e-4, 3.8785e-5, 1000.0, 0.0087)
    assert (a.noise_density, a.bias_random_walk, a.bias_correlation_time, a.turn_on_bias_sigma) == (
        1.86e-3, 6.0e-3, 300.0, 0.196)
