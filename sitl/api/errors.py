"""What the API raises: one :class:`VehicleError` naming the thing, and its kind for a predicate that never held."""

from __future__ import annotations

__all__ = ["VehicleError", "ConditionTimeout"]


class VehicleError(RuntimeError):
    """Bad use of the API, or a vehicle that failed: ``str()`` is one line for the user.

    Raised after everything the vehicle had started is stopped and its
    temporary folder removed. It names the thing: a mission file that does not
    parse, a controller that does not exist, a port in use, a process that
    died (with its log's path).

    Examples
    --------
    >>> try:
    ...     Vehicle(controller="pid")
    ... except VehicleError as exc:
    ...     print(exc)
    controller 'pid': no such controller (one of wang_su_paper, wang_su_repaired, se3, backstepping)
    """


class ConditionTimeout(VehicleError, AssertionError):
    """``Vehicle.run_until``: the predicate did not hold within its simulated time.

    An ``AssertionError`` too, so pytest reports it as a failed test, not an
    error; the message names the predicate (a function's name, a lambda's
    source) and the simulated times it was looked at.

    Examples
    --------
    >>> v.run_until(lambda v: v.state.altitude_m > 50, sim_timeout=10)
    Traceback (most recent call last):
    ConditionTimeout: run_until(lambda v: v.state.altitude_m > 50): still false after 10 s of simulated time ...
    """
