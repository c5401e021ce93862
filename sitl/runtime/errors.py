"""What starting a vehicle's processes raises: one :class:`LaunchError` for the user."""

from __future__ import annotations

__all__ = ["LaunchError"]


class LaunchError(RuntimeError):
    """A process would not start, was not ready in time, or died (one line for the user)."""
