"""sitl.campaign.metrics: the definitions on series whose answers are known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.campaign.metrics import METRICS, failed_metrics, flight_metrics
from sitl.campaign.spec import Criteria

T = np.arange(0.0, 20.0, 0.01)


def _series(err_n):
    pos = np.zeros((T.size, 3))
    pos[:, 0] = err_n
    return pos, np.zeros((T.size, 3)), np.zeros((T.size, 3))


def test_rms_windows_max_error_and_settled_time():
    err = np.where(T < 5.0, 2.0, 0.05)  # 2 m until t = 5 s, then 5 cm
    pos, ref, sig = _series(err)
    m = flight_metrics(T, pos, ref, sig, 0.0, 10.0, Criteria(rms_max=0.1, max_error_max=0.1))
    assert set(METRICS) <= set(m)
    assert math.isclose(m["rms_x"], math.sqrt((500 * 4.0 + 1500 * 0.0025) / 2000))
    assert math.isclose(m["rms_w_x"], 0.05) and m["rms_w_y"] == 0.0 and math.isclose(m["rms_w"], 0.05)
    assert m["max_err"] == 2.0 and math.isclose(m["max_err_w"], 0.05)
    assert math.isclose(m["settle_time"], 5.0)  # first t after which |e| <= 0.1 m for good
    assert m["max_tilt_deg"] == 0.0 and math.isnan(m["ground_strike_t"])
    assert m["passed"] and m["reason"] == "" and m["finite"]


def test_unsettled_tilt_ground_and_every_reason():
    err = 0.3 * np.ones(T.size)
    pos, ref, sig = _series(err)
    pos[T >= 12.0, 2] = 1.0  # down to 1 m NED
    sig[:, 0] = math.tan(math.radians(70.0) / 4)  # 70 deg roll
    m = flight_metrics(T, pos, ref, sig, 0.0, 10.0,
                       Criteria(rms_max=0.2, max_error_max=0.5, tilt_max_deg=60.0, ground_ned=1.0))
    assert math.isnan(m["settle_time"])
    assert math.isclose(m["max_tilt_deg"], 70.0)
    assert math.isclose(m["ground_strike_t"], 12.0)
    assert not m["passed"]
    assert m["reason"].split("; ") == ["rms 0.943 m > 0.2 m", "max error 1.04 m > 0.5 m", "tilt 70 deg > 60 deg",
                                       "ground strike at t=12.000 s"]


def test_non_finite_state_or_error_fails_without_raising():
    pos, ref, sig = _series(np.zeros(T.size))
    pos[1500:, 1] = np.nan
    m = flight_metrics(T, pos, ref, sig, 0.0, 10.0, Criteria())
    assert not m["finite"] and not m["passed"] and m["reason"] == "diverged: non-finite state at t=15.000 s"
    assert math.isnan(m["rms_w"])
    pos, ref, sig = _series(np.full(T.size, 1e300))
    m = flight_metrics(T, pos, ref, sig, 0.0, 10.0, Criteria())
    assert m["finite"] and not m["passed"] and m["reason"] == "diverged: error not finite"
    f = failed_metrics("diverged: ValueError: x")
    assert set(METRICS) <= set(f) and f["passed"] is False and f["finite"] is False


def test_actuator_rates_over_the_window():
    from sitl.campaign.spec import Criteria

    t = np.arange(0.0, 20.0, 0.002)
    z = np.zeros((t.size, 3))
    act = np.zeros((t.size, 4))
    act[:, 0] = 40.0 + np.sin(2 * np.pi * t) / (2 * np.pi)  # N: rate cos(2 pi t), RMS 1/sqrt(2) over 10 periods
    act[:, 1] = 0.1 * t  # N m: a ramp, rate 0.1
    m = flight_metrics(t, z, z, z, 0.0, 10.0, Criteria(), actuators=act)
    assert m["thrust_rate_rms_w"] == pytest.approx(1 / np.sqrt(2), rel=2e-3)
    assert m["torque_rate_rms_w"] == pytest.approx(0.1, rel=1e-9)
    assert math.isnan(flight_metrics(t, z, z, z, 0.0, 10.0, Criteria())["torque_rate_rms_w"])  # no series
