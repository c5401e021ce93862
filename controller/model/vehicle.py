"""Physical parameters of the vehicle: the plant's true values and the controller's nominal ones.

The same dataclass serves both: the simulator is built from the true model,
the controller from the nominal one (``m0``, ``J0`` of eq. 9).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

__all__ = ["VehicleModel"]


@dataclass(frozen=True)
class VehicleModel:
    mass: float = 4.0  # kg (Section VI)
    inertia_diag: tuple[float, float, float] = (0.08, 0.08, 0.14)  # kg m^2 (Section VI)
    gravity: float = 9.81  # m/s^2, along +z NED
    thrust_lag: float = 0.05  # s, eps2 t_T / K_T of eq. (16): first-order thrust actuator
    torque_lag: float = 0.05  # s, eps2 t_tau / K_tau of eq. (16): first-order torque actuator
    thrust_max: float = 100.0  # N, actuator saturation (about 2.5 g at 4 kg)
    torque_max: float = 3.0  # N m, per axis, actuator saturation

    def __post_init__(self) -> None:
        if not (self.mass > 0 and all(j > 0 for j in self.inertia_diag)):
            raise ValueError("mass and inertia must be positive")
        if not (self.thrust_lag > 0 and self.torque_lag > 0):
            raise ValueError("actuator lags must be positive")

    @property
    def inertia(self) -> np.ndarray:
        """Inertia matrix ``J``, body frame, kg m^2."""
        return np.diag(self.inertia_diag)

    @property
    def hover_thrust(self) -> float:
        """``m g``, N."""
        return self.mass * self.gravity

    def scaled(self, mass_ratio: float, inertia_ratio=None) -> "VehicleModel":
        """A nominal model with ``m0 = ratio m`` and ``J0 = ratio J`` (eq. 9 perturbation).

        ``inertia_ratio``: one ratio for the three axes, or three (``Jx0/Jx, Jy0/Jy, Jz0/Jz``);
        ``None`` takes ``mass_ratio``.
        """
        ir = mass_ratio if inertia_ratio is None else inertia_ratio
        per_axis = tuple(ir) if isinstance(ir, (tuple, list)) else (ir, ir, ir)
        if len(per_axis) != 3:
            raise ValueError(f"inertia_ratio: one number or three, got {ir!r}")
        return replace(
            self,
            mass=self.mass * mass_ratio,
            inertia_diag=tuple(j * r for j, r in zip(self.inertia_diag, per_axis)),
        )
