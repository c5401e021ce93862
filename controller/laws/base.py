"""The one interface every controller implements.

A controller takes the measured plant state ``x`` (layout in
:mod:`controller.model.state`) and a reference with derivatives up to snap, and
returns the desired thrust ``T_d`` (N) and torque ``tau_d`` (N m, body). It
holds its own observers; ``reset`` re-initialises them from a state, which is
what a restarted controller process does on its first message.

Gains are a frozen dataclass of :func:`controller.params.param` fields: each
carries the parameter name the ground station sees, its bounds and unit.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

from controller.params import param_table, with_param

__all__ = ["Controller", "Diagnostics"]


@dataclass(frozen=True)
class Diagnostics:
    """What a controller exposes for the ground station and the plots."""

    dist_accel_ned: np.ndarray  # (3,) estimated compound translational disturbance, m/s^2
    dist_rot: np.ndarray  # (3,) estimated compound rotational disturbance, rad/s^2
    sigma_d: np.ndarray  # (3,) desired attitude, MRP
    omega_d_body: np.ndarray  # (3,) desired angular rate, rad/s


class Controller(abc.ABC):
    """Reference in, ``(T_d, tau_d)`` out. Subclasses keep the math in numba kernels."""

    name: str = "controller"

    @abc.abstractmethod
    def reset(self, t: float, x: np.ndarray) -> None:
        """Re-initialise every observer and integrator from the state ``x`` at time ``t``."""

    @abc.abstractmethod
    def update(self, t: float, x: np.ndarray, ref: np.ndarray) -> tuple[float, np.ndarray]:
        """One control period: returns ``(thrust_N, torque_body_Nm)`` held until the next call."""

    @abc.abstractmethod
    def update_attitude(self, t: float, x: np.ndarray, sigma_d, omega_d_body, thrust: float) -> tuple[float, np.ndarray]:
        """One control period on an attitude setpoint (an offboard SET_ATTITUDE_TARGET), straight into the
        law's rotational loop: attitude ``sigma_d`` (MRP of ``R_d``), body rate ``omega_d_body`` (rad/s), thrust (N).

        After it, :meth:`reset` before flying a reference again (the translational observers have not run).
        """

    @abc.abstractmethod
    def diagnostics(self) -> Diagnostics:
        """Observer estimates and the desired attitude from the last :meth:`update`."""

    @property
    @abc.abstractmethod
    def gains(self):
        """The frozen gains dataclass in force."""

    @abc.abstractmethod
    def set_gains(self, gains) -> None:
        """Replace the gains; takes effect at the next :meth:`update`."""

    def params(self) -> list[tuple[str, float]]:
        g = self.gains
        return [(s.name, float(getattr(g, s.field))) for s in param_table(type(g))]

    def set_param(self, name: str, value: float) -> float:
        """Set one parameter by its ground-station name; returns the value in force."""
        new = with_param(self.gains, name, value)
        self.set_gains(new)
        spec = next(s for s in param_table(type(new)) if s.name == name)
        return float(getattr(new, spec.field))
