"""What the API raises: one :class:`VehicleError` naming the thing, and its kind for a predicate that never held."""

from __future__ import annotations

__all__ = ["VehicleError", "ConditionTimeout"]


class VehicleError(RuntimeError):
    """Bad use of the API, or a vehicle that failed (one line for the user)."""


class ConditionTimeout(VehicleError, AssertionError):
    """:meth:`Vehicle.run_until`: the predicate did not hold within its simulated time."""
