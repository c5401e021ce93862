"""The simulator's true state as a test reads it, and the constants a test counts in."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.model.state import OMEGA, POS, SIGMA, THRUST, TORQUE, VEL
from controller.transport import wire
from sitl import report

__all__ = ["TrueState", "CONTROL_DT_S", "AIRBORNE_M"]

CONTROL_DT_S = 0.002  # s, the simulator's control period (python -m sitl --control-dt default)
AIRBORNE_M = report.AIRBORNE_M  # m above home: counted as flying


@dataclass(frozen=True)
class TrueState:
    """The simulator's true state at step ``seq``, exact where a stepped clock stands.

    Frames and units as ``controller.model.state``: NED about home, body FRD.

    Attributes
    ----------
    seq : int
        The control step (one per 2 ms).
    t : float
        Simulated time, s.
    pos_ned, vel_ned : numpy.ndarray
        Position (m) and velocity (m/s), north, east, down about home.
    sigma : numpy.ndarray
        Attitude: the MRP of body FRD -> NED.
    omega_body : numpy.ndarray
        Body rates, rad/s.
    thrust_n : float
        The actuators' actual thrust, N.
    torque_body : numpy.ndarray
        The actuators' actual torque, N m, body axes.
    on_ground : bool
        Resting on the ground plane.
    paused : bool
        The clock stands at this step.

    Examples
    --------
    >>> v.run_for(15.0)  # returns the state there, as v.state does
    >>> s = v.state
    >>> assert abs(s.altitude_m - 5.0) < 0.05 and not s.on_ground
    """

    seq: int
    t: float  # s, simulated
    pos_ned: np.ndarray  # m
    vel_ned: np.ndarray  # m/s
    sigma: np.ndarray  # MRP of body FRD -> NED
    omega_body: np.ndarray  # rad/s
    thrust_n: float  # actual thrust of the actuators, N
    torque_body: np.ndarray  # actual torque, N m
    on_ground: bool
    paused: bool  # the clock stands at this step

    @classmethod
    def from_reply(cls, r: wire.ClockReply) -> "TrueState":
        x = np.asarray(r.x, dtype=float)
        return cls(int(r.seq), float(r.t), x[POS].copy(), x[VEL].copy(), x[SIGMA].copy(), x[OMEGA].copy(),
                   float(x[THRUST]), x[TORQUE].copy(), bool(r.on_ground), bool(r.paused))

    @property
    def altitude_m(self) -> float:
        """Height above home, m (``-pos_ned[2]``)."""
        return float(-self.pos_ned[2])
