"""Flight plans taken from a moving reference stay inside the box of where they start, stop and go.

A manoeuvre may be interrupted at any moment (a go-to one second into a
takeoff, a hold during a landing, an orbit from a return): the plan that
takes over starts from the reference in force, velocity to snap included.
Generated interruptions: a source trajectory (takeoff, landing, go-to,
return, orbit) sampled at a random time, then each plan that can take over.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from controller.autopilot.flightplan import (
    ENVELOPE_MARGIN_M,
    HOLD_FLOOR_M,
    plan_goto,
    plan_hold,
    plan_land,
    plan_return,
    plan_takeoff,
    within_envelope,
)
from controller.autopilot.settings import FlightSettings
from controller.model.state import REF_POS, REF_VEL, REFERENCE_SIZE

S = FlightSettings()
HOVER = np.zeros(REFERENCE_SIZE)


def _hover(n: float, e: float, alt: float, yaw: float = 0.0) -> np.ndarray:
    ref = HOVER.copy()
    ref[REF_POS] = (n, e, -alt)
    ref[15] = yaw
    return ref


targets = st.tuples(st.floats(-200, 200), st.floats(-200, 200), st.floats(5, 60))


@st.composite
def moving_references(draw):
    """A reference sampled mid-manoeuvre: (name, ref (18,), t)."""
    kind = draw(st.sampled_from(["takeoff", "land", "goto", "return", "brake"]))
    alt = draw(st.floats(2.0, 40.0))
    if kind == "takeoff":
        plan = plan_takeoff(0.0, (0.0, 0.0, 0.0), 0.0, alt, S)
    elif kind == "land":
        plan = plan_land(0.0, _hover(3.0, -2.0, alt), S)
    elif kind == "goto":
        n, e, a = draw(targets)
        plan = plan_goto(0.0, _hover(0.0, 0.0, alt), (n, e, -a), math.nan, math.nan, S)
    elif kind == "return":
        n, e, _ = draw(targets)
        plan = plan_return(0.0, _hover(n, e, alt), (0.0, 0.0, 0.0), S)
    else:
        n, e, a = draw(targets)
        going = plan_goto(0.0, _hover(0.0, 0.0, alt), (n, e, -a), math.nan, math.nan, S)
        t_brake = draw(st.floats(0.05, 1.0)) * going.t_end
        plan = plan_hold(t_brake, going.trajectory.sample(t_brake), S)
        t = t_brake + draw(st.floats(0.0, 1.0)) * max(plan.t_end - t_brake, 0.01)
        return kind, plan.trajectory.sample(t), t
    t_end = plan.t_end if math.isfinite(plan.t_end) else plan.trajectory.duration
    t = draw(st.floats(0.0, 1.0)) * max(t_end, 0.01)
    return kind, plan.trajectory.sample(t), t


def _farthest_stop(ref: np.ndarray) -> np.ndarray:
    v0 = ref[REF_VEL]
    return ref[REF_POS] + v0 * float(np.linalg.norm(v0)) * 3.0 / S.acc_max


def _stop_box(ref: np.ndarray, *points) -> tuple[np.ndarray, np.ndarray]:
    """The box of the start, the farthest point a brake may stop at (3 |v|^2 / a along v,
    :func:`controller.trajectory.min_snap.brake`) and ``points``, with the margin."""
    stop = _farthest_stop(ref)
    p0 = ref[REF_POS]
    pts = np.stack([p0, stop, *[np.asarray(p, dtype=float) for p in points]])
    return pts.min(axis=0) - ENVELOPE_MARGIN_M, pts.max(axis=0) + ENVELOPE_MARGIN_M


FAST = settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(moving_references(), targets)
def test_a_goto_from_any_moment_stays_between_start_stop_and_target(src, target):
    kind, ref, t0 = src
    n, e, a = target
    plan = plan_goto(t0, ref, (n, e, -a), math.nan, math.nan, S)
    r = plan.trajectory.sample_many(np.linspace(t0, plan.t_end + 1.0, 800))[:, 0:3]
    lo, hi = _stop_box(ref, (n, e, -a))
    assert np.all(r >= lo - 1e-9) and np.all(r <= hi + 1e-9), (kind, ref[0:9], r.min(axis=0), r.max(axis=0), lo, hi)
    assert np.allclose(r[-1], (n, e, -a), atol=1e-6)


@FAST
@given(moving_references())
def test_a_hold_from_any_moment_stops_where_the_reference_would(src):
    kind, ref, t0 = src
    plan = plan_hold(t0, ref, S)
    r = plan.trajectory.sample_many(np.linspace(t0, plan.t_end + 1.0, 400))[:, 0:3]
    p0, stop = ref[REF_POS], _farthest_stop(ref)
    lo = np.minimum(p0, stop) - ENVELOPE_MARGIN_M
    hi = np.maximum(p0, stop) + ENVELOPE_MARGIN_M
    assert np.all(r >= lo - 1e-9) and np.all(r <= hi + 1e-9), (kind, ref[0:9])
    assert r[-1][2] <= max(p0[2], stop[2]) + ENVELOPE_MARGIN_M  # no sink below where it stopped


@FAST
@given(moving_references(), st.tuples(st.floats(-200, 200), st.floats(-200, 200)))
def test_a_return_from_any_moment_never_climbs_above_its_return_altitude(src, home_ne):
    kind, ref, t0 = src
    home = (home_ne[0], home_ne[1], 0.0)
    plan = plan_return(t0, ref, home, S)
    r = plan.trajectory.sample_many(np.linspace(t0, plan.t_end, 800))[:, 0:3]
    p0 = ref[REF_POS]
    ceiling = min(p0[2], -S.rtl_return_alt, _farthest_stop(ref)[2])
    assert r[:, 2].min() >= ceiling - ENVELOPE_MARGIN_M, (kind, ref[0:9])


def test_a_hold_braking_a_descent_near_the_ground_never_reaches_it():
    """POSCTL sticks 0.2 m up, 4.6 m/s sideways and 0.6 m/s down, then the stick loss's Hold (recorded
    sequence ``posctl_stick_descent_into_the_ground``): the descent stops above the ground, back to
    HOLD_FLOOR_M, while the horizontal brakes as before."""
    ref = _hover(-3.5, 14.6, 0.22)
    ref[REF_VEL] = (-1.95, 4.19, 0.6)
    plan = plan_hold(17.5, ref, S)
    r = plan.trajectory.sample_many(np.linspace(17.5, plan.t_end + 5.0, 2000))
    assert -r[:, 2].min() <= HOLD_FLOOR_M + 1e-9 and r[:, 2].max() < -0.05
    np.testing.assert_allclose(r[-1, 2], -HOLD_FLOOR_M, atol=1e-9)
    np.testing.assert_allclose(r[-1, 3:15], 0.0, atol=1e-9)


@pytest.mark.parametrize("t_hold", [0.5, 1.0, 1.5])
def test_the_goto_of_mavsdk_goto_py_one_second_into_a_takeoff_does_not_dive(t_hold):
    """MAVSDK's goto.py: takeoff, Hold after ~1 s, then a go-to 190 m west and 20 m up."""
    climb = plan_takeoff(0.0, (0.0, 0.0, 0.0), 0.0, S.takeoff_alt, S)
    hold = plan_hold(t_hold, climb.trajectory.sample(t_hold), S)
    t1 = t_hold + 0.002
    ref = hold.trajectory.sample(t1)
    plan = plan_goto(t1, ref, (0.0, -190.0, -20.0), math.nan, math.nan, S)
    r = plan.trajectory.sample_many(np.linspace(t1, plan.t_end, 2000))
    assert r[:, 2].max() <= ref[2] + ENVELOPE_MARGIN_M  # never lower than where the hold caught it
    assert r[:, 2].min() >= -20.0 - ENVELOPE_MARGIN_M
    assert within_envelope(plan.trajectory, t1, plan.t_end, ref, (0.0, -190.0, -20.0), S.acc_max)
