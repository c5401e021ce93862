"""Predicates for ``run_until``: each takes the vehicle (or the fleet) and says whether it holds now.

Judged on the true state and the controller's status, both exact at a
standing clock, so a stepped run stops at the same simulated time every time.
"""

from __future__ import annotations

import inspect
from typing import TYPE_CHECKING, Callable

from sitl.api.state import AIRBORNE_M

if TYPE_CHECKING:
    from sitl.api.vehicle import Vehicle

__all__ = ["landed", "airborne", "mission_done", "describe", "holds"]


def landed(v: "Vehicle") -> bool:
    """The vehicle flew (was seen airborne), is back on the ground and disarmed.

    Parameters
    ----------
    v : Vehicle
        The vehicle ``run_until`` looks at.

    Returns
    -------
    bool

    Examples
    --------
    >>> v.upload_mission()
    >>> v.start_mission()
    >>> t_landed = v.run_until(landed, sim_timeout=300)  # the simulated time it held at
    """
    st = v.state
    return v.was_airborne and st.altitude_m < AIRBORNE_M and not v.status.armed


def airborne(v: "Vehicle") -> bool:
    """More than ``AIRBORNE_M`` (0.01 m) above home.

    Parameters
    ----------
    v : Vehicle
        The vehicle ``run_until`` looks at.

    Returns
    -------
    bool

    Examples
    --------
    >>> v.gcs.arm(check=True)
    >>> v.gcs.takeoff(5.0, check=True)
    >>> t_off = v.run_until(airborne, sim_timeout=10)
    """
    return v.state.altitude_m > AIRBORNE_M


def mission_done(v: "Vehicle") -> bool:
    """The controller reached the last item of the vehicle's mission.

    Parameters
    ----------
    v : Vehicle
        The vehicle ``run_until`` looks at (``v.mission`` gives the count).

    Returns
    -------
    bool

    Examples
    --------
    >>> v.upload_mission()
    >>> v.start_mission()
    >>> t_done = v.run_until(mission_done, sim_timeout=300)
    """
    st = v.status
    n = v.mission_items
    return n > 0 and st.mission_reached >= n - 1


def describe(pred: Callable) -> str:
    """A predicate's name for an error message: a function's name, a lambda's source text."""
    name = getattr(pred, "__name__", None) or repr(pred)
    if name == "<lambda>":
        try:
            src = inspect.getsource(pred).strip()
            i = src.find("lambda")
            src = src[i:] if i >= 0 else src
            depth = 0
            for k, c in enumerate(src):  # cut at the end of the lambda (a closing bracket or comma outside it)
                if c in "([{":
                    depth += 1
                elif c in ")]}":
                    if depth == 0:
                        src = src[:k]
                        break
                    depth -= 1
                elif c == "," and depth == 0:
                    src = src[:k]
                    break
            return src.strip()
        except (OSError, TypeError):
            return "<lambda>"
    return name


def holds(pred: Callable, v) -> bool:
    """``pred(v)`` as a bool (a predicate of no arguments is called without one)."""
    try:
        return bool(pred(v))
    except TypeError as exc:
        if "positional argument" in str(exc):
            return bool(pred())  # a predicate of no arguments
        raise
