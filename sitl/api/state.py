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
    """The simulator's true state at step ``seq`` (frames and units as :mod:`controller.model.state`)."""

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
        """m above home."""
        return float(-self.pos_ned[2])
