"""Records of the simulated sensors through sitl.physics.world.World, for the sensor tests."""

from __future__ import annotations

import numpy as np

from controller.model import measurements as M
from controller.model.vehicle import VehicleModel
from sitl.physics.ground import Ground
from sitl.physics.plant import Plant
from sitl.physics.world import World
from sitl.sensors.suite import SensorConfig

MODEL = VehicleModel()


def resting_world(config: SensorConfig = SensorConfig(), seed: int = 0, x0=None, ground: bool = True) -> World:
    """A world whose vehicle rests on the ground at home, level (or starts at ``x0`` in free flight)."""
    plant = Plant(MODEL, ground=Ground() if ground else None, x0=x0)
    return World(plant, sensors=config, seed=seed)


def record(world: World, seconds: float, control_dt: float = 0.002, thrust: float = 0.0):
    """Step ``world`` holding a command; returns the sensor blocks of every period (N, MEAS_SIZE) and the
    true states at their ends (N, 16)."""
    n_sub = round(control_dt / world.dt)
    n = int(round(seconds / control_dt))
    blocks = np.empty((n, M.MEAS_SIZE))
    xs = np.empty((n, 16))
    torque = np.zeros(3)
    for k in range(n):
        world.step(thrust, torque, n_sub)
        blocks[k] = world.measurements
        xs[k] = world.x
    return blocks, xs


def new_samples(blocks: np.ndarray, flag: int, start: int, size: int) -> np.ndarray:
    """The samples of a slow sensor (rows flagged new), ``(n, size)``."""
    sel = (blocks[:, M.M_FLAGS].astype(int) & flag) != 0
    return blocks[sel, start:start + size]
