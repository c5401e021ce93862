"""controller/trajectory/shaper.py: targets to a reference smooth to snap, within limits, with no overshoot."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.trajectory.shaper import ACCELERATION, POSITION, VELOCITY, Shaper

DT = 0.002


def hover(down=-5.0):
    r = np.zeros(18)
    r[2] = down
    return r


def run(s, seconds, t0=0.0):
    return np.array([s.sample(t0 + k * DT) for k in range(int(round(seconds / DT)))])


def test_a_5m_step_has_no_overshoot_and_stays_within_the_limits():
    s = Shaper(0.0, hover(), speed_max=5.0, acc_max=3.0)
    s.set_target(POSITION, (5.0, 0.0, -5.0), yaw=1.0)
    R = run(s, 12.0)
    assert R[:, 0].max() <= 5.0 + 1e-9 and abs(R[-1, 0] - 5.0) < 1e-6
    assert np.linalg.norm(R[:, 3:6], axis=1).max() <= 5.0 and np.linalg.norm(R[:, 6:9], axis=1).max() <= 3.0
    assert abs(R[-1, 15] - 1.0) < 1e-6 and np.abs(R[:, 16]).max() <= 0.8 + 1e-9


def test_position_to_snap_are_continuous_through_target_changes():
    s = Shaper(0.0, hover(), speed_max=5.0, acc_max=3.0)
    R = []
    for k, target in enumerate([(5, 0, -5), (5, 5, -7), (0, 0, -5)]):
        s.set_target(POSITION, target)
        R.append(run(s, 4.0, t0=k * 4.0))
    R = np.concatenate(R)
    # position .. jerk: each step's change is the next derivative times DT (no jump anywhere, target changes included)
    change = np.diff(R[:, 0:12], axis=0)
    slope = 0.5 * (R[:-1, 3:15] + R[1:, 3:15]) * DT
    assert np.abs(change - slope).max() < 1e-3
    assert np.abs(np.diff(R[:, 12:15], axis=0)).max() < 0.2  # snap: continuous (crackle bounded)


def test_a_circle_streamed_at_20hz_with_its_derivatives_is_flown_within_3cm():
    r, v = 5.0, 2.0
    w = v / r
    ref0 = np.r_[r, 0.0, -5.0, 0.0, v, 0.0, -v * w, 0.0, 0.0, np.zeros(9)]
    s = Shaper(0.0, ref0, speed_max=5.0, acc_max=3.0)
    err = []
    for k in range(int(30 / DT)):
        t = k * DT
        if k % 25 == 0:  # 20 Hz
            th = w * t
            s.set_target(POSITION, (r * math.cos(th), r * math.sin(th), -5.0), (-v * math.sin(th), v * math.cos(th), 0.0),
                         (-v * w * math.cos(th), -v * w * math.sin(th), 0.0))
        ref = s.sample(t)
        if t > 5.0:
            err.append(math.hypot(ref[0] - r * math.cos(w * t), ref[1] - r * math.sin(w * t)))
    assert np.sqrt(np.mean(np.square(err))) < 0.03


def test_velocity_and_acceleration_targets_and_limits():
    s = Shaper(0.0, hover(), speed_max=10.0, acc_max=3.0)
    s.set_target(VELOCITY, (20.0, 0.0, 0.0), yaw_rate=5.0)  # beyond both limits
    R = run(s, 10.0)
    assert abs(R[-1, 3] - 10.0) < 1e-3 and R[:, 3].max() <= 10.0 + 1e-9 and np.abs(R[:, 6]).max() <= 3.0
    s.set_target(ACCELERATION, (0.0, 1.0, 0.0))
    R = run(s, 3.0, t0=10.0)
    assert abs(R[-1, 7] - 1.0) < 0.05 and R[:, 4].max() > 1.0 and np.linalg.norm(R[:, 3:6], axis=1).max() <= 10.0 + 1e-9


def test_same_targets_same_reference_bit_for_bit_and_bad_targets_refused():
    def once():
        s = Shaper(0.0, hover(), speed_max=5.0, acc_max=3.0)
        s.set_target(POSITION, (3.0, 1.0, -6.0), yaw=-2.0)
        return run(s, 5.0)

    assert np.array_equal(once(), once())
    s = Shaper(0.0, hover(), speed_max=5.0, acc_max=3.0)
    s.set_target(POSITION, (3.0, 0.0, -5.0))
    for bad in ((math.nan, 0.0, 0.0), (math.inf, 0.0, 0.0)):
        with pytest.raises(ValueError):
            s.set_target(POSITION, bad)
    assert np.array_equal(s.target, (3.0, 0.0, -5.0))
    with pytest.raises(ValueError):
        Shaper(0.0, np.full(18, math.nan), speed_max=5.0, acc_max=3.0)


def test_started_from_a_moving_reference_it_goes_on_then_brakes_within_the_limits():
    """A mode taken over in a 4.9 m/s climb (position mode from a go-to's climb): the reference goes on at
    once as it was (no jump in any derivative) and brakes to the sticks' descent within the acceleration limit."""
    ref = hover(-16.6)
    ref[5], ref[8] = -4.9, 0.3  # climbing, still accelerating a little
    s = Shaper(0.0, ref, speed_max=10.0, acc_max=3.0)
    s.set_target(VELOCITY, (0.0, 0.0, 0.6))
    R = run(s, 6.0)
    assert np.allclose(R[0, 3:9], ref[3:9], atol=0.05)
    assert np.abs(R[:, 6:9]).max() <= 3.0 and abs(R[-1, 5] - 0.6) < 0.02
