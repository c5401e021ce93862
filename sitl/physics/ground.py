"""A flat ground at ``z = height_ned`` (NED, so the vehicle is above it while ``z < height_ned``).

Contact model (a hybrid one, not a spring: no stiff dynamics in the 1 ms RK4):

- On the ground the vehicle rests: position, velocity, attitude and angular
  rate are held (landing gear with static friction); the actuators keep
  responding to the commands.
- Lift-off: at the start of a step, when the net vertical force is upward,
  ``m g - (R e3)_z T + d1_z < 0`` (NED), i.e. the thrust's vertical part exceeds
  the weight (and the vertical disturbance), the vehicle is released.
- Touch-down: when a free step ends below the ground (``z > height_ned``),
  the vehicle is put back on the surface with zero velocity and rate
  (perfectly inelastic), it is on the ground again, the touch-down is counted
  and its speed recorded. It can never sink through the ground.
"""

from __future__ import annotations

from dataclasses import dataclass

from numba import njit

from controller.math.mrp import thrust_axis_ned

__all__ = ["Ground", "lifts_off", "touch_down"]


@dataclass(frozen=True)
class Ground:
    """Flat ground plane."""

    height_ned: float = 0.0  # m, the surface's down coordinate (0 = home altitude)


@njit(cache=True)
def lifts_off(x, thrust, mass, gravity, d1_down):
    """True when the net vertical force on a resting vehicle points up (NED ``z`` negative)."""
    _, _, rz = thrust_axis_ned(x[6], x[7], x[8])
    normal = mass * gravity - rz * thrust + d1_down  # N, what the ground must push back
    return normal < 0.0


@njit(cache=True)
def touch_down(x, height_ned):
    """If ``x`` is below the ground, put it on it at rest; returns the impact speed (m/s) or -1."""
    if x[2] <= height_ned:
        return -1.0
    speed = (x[3] * x[3] + x[4] * x[4] + x[5] * x[5]) ** 0.5
    x[2] = height_ned
    for i in range(3, 6):
        x[i] = 0.0
    for i in range(9, 12):
        x[i] = 0.0
    return speed
