"""Ground contact: rest, lift-off, touch-down, no sinking."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.math import mrp
from controller.model.vehicle import VehicleModel
from sitl.physics.disturbances import ConstantDisturbance
from sitl.physics.ground import Ground
from sitl.physics.plant import Plant

MODEL = VehicleModel()
MG = MODEL.hover_thrust
ZERO = np.zeros(3)


def test_default_plant_rests_on_ground_at_origin():
    p = Plant(MODEL)
    assert p.on_ground and p.touchdowns == 0
    assert np.all(p.x == 0.0)
    for T in (0.0, 0.5 * MG, MG):  # up to exactly the weight: stays put
        p.step(T, np.array([0.2, -0.1, 0.05]), n=500)
        assert p.on_ground
        assert np.all(p.x[0:12] == 0.0)
    assert p.touchdowns == 0


def test_rest_with_downward_disturbance():
    p = Plant(MODEL, disturbance=ConstantDisturbance(force_ned=(0.0, 0.0, 10.0)))
    p.step(1.2 * MG, ZERO, n=1000)  # 1.2 m g < m g + 10 N
    assert p.on_ground and p.x[2] == 0.0


def test_lift_off_when_thrust_exceeds_weight():
    p = Plant(MODEL)
    Td = 1.2 * MG
    t_cross = -MODEL.thrust_lag * math.log(1.0 - 1.0 / 1.2)  # T(t) = m g
    lifted_at = None
    for _ in range(1000):
        p.step(Td, ZERO)
        if lifted_at is None and not p.on_ground:
            lifted_at = p.t
    assert lifted_at is not None
    assert abs(lifted_at - t_cross) <= 2 * p.dt
    assert p.x[2] < -0.1 and p.x[5] < 0.0  # climbing (NED up is -z)


def test_tilted_vehicle_needs_vertical_thrust_to_lift():
    x0 = np.zeros(16)
    x0[6:9] = mrp.from_quaternion(np.array([math.cos(math.pi / 12), math.sin(math.pi / 12), 0.0, 0.0]))  # 30 deg roll
    p = Plant(MODEL, x0=x0)
    p.step(1.1 * MG, ZERO, n=1000)  # 1.1 cos 30 = 0.95 < 1
    assert p.on_ground
    p.step(1.25 * MG, ZERO, n=1000)  # 1.25 cos 30 = 1.08 > 1
    assert not p.on_ground


def test_touch_down_detected_counted_and_no_sinking():
    x0 = np.zeros(16)
    x0[2] = -5.0  # 5 m up
    x0[3] = 1.0  # drifting north
    p = Plant(MODEL, x0=x0)
    assert not p.on_ground
    deepest = -math.inf
    while not p.on_ground and p.t < 5.0:
        p.step(0.0, ZERO)
        deepest = max(deepest, p.x[2])
    assert p.on_ground and p.touchdowns == 1
    assert deepest <= 0.0
    v_impact = math.hypot(1.0, math.sqrt(2 * MODEL.gravity * 5.0))
    assert p.last_touchdown_speed == pytest.approx(v_impact, rel=0.01)
    assert p.t == pytest.approx(math.sqrt(2 * 5.0 / MODEL.gravity), abs=2 * p.dt)
    # at rest afterwards, never below the surface
    for _ in range(500):
        p.step(0.0, ZERO)
        assert p.x[2] == 0.0 and np.all(p.x[3:6] == 0.0)


def test_take_off_and_land_twice():
    p = Plant(MODEL)
    for flight in (1, 2):
        p.step(1.3 * MG, ZERO, n=600)
        assert not p.on_ground
        z_top = p.x[2]
        assert z_top < -0.2
        while not p.on_ground and p.t < 100:
            p.step(0.8 * MG, ZERO, n=2)
            assert p.x[2] <= 0.0
        assert p.touchdowns == flight
    assert p.on_ground


def test_ground_height_and_initial_state_below_ground():
    g = Ground(height_ned=-10.0)
    p = Plant(MODEL, ground=g)
    assert p.on_ground and p.x[2] == -10.0
    x0 = np.zeros(16)
    x0[2] = -8.0  # 2 m below that ground
    x0[5] = 3.0
    p = Plant(MODEL, ground=g, x0=x0)
    assert p.on_ground and p.x[2] == -10.0 and p.x[5] == 0.0


def test_no_ground_means_free_fall_through_zero():
    p = Plant(MODEL, ground=None, x0=np.zeros(16))
    p.step(0.0, ZERO, n=500)
    assert p.x[2] > 1.0 and not p.on_ground and p.touchdowns == 0
