"""Whether a mission flight is over, judged where a stepped clock stands: one rule for the asker and the clock.

``vtol-sitl fly`` runs the clock until the flight is over, looked at every
second of simulated time (:data:`sitl.fly.CHECK_EVERY_S`): the last item
reached and the vehicle on the ground or disarmed, or disarmed on the ground
after having flown (:func:`flight_over`). The look can be made by the asker
(:meth:`sitl.api.Vehicle.flight_over` on a vehicle whose clock
stands, the controller's status asked for) or by the simulator's clock
itself (:class:`FlightCheck`, a :class:`~controller.transport.wire.FlightCheckRequest`),
which then stands only where the flight is over instead of at every look.
Both judge the same values at the same steps, so both stop the flight at the
same step: the same record, the same digest.

What the clock judges with, at step ``k`` (state ``k`` answered by command
``k``, not integrated yet): the true state ``k`` (height above home,
``on_ground``) and the controller's status after step ``k``
(``armed``, ``mission_reached``), which the controller sends on the command
key, before the command of the step where it changed
(:class:`controller.transport.node.ControllerNode`): when command ``k``
has come, so has every change up to step ``k``. "Flown" is what the asker
sees: above :data:`~sitl.report.AIRBORNE_M` at one of the looks.
"""

from __future__ import annotations

from sitl.report import AIRBORNE_M

__all__ = ["flight_over", "FlightCheck"]


def flight_over(items: int, reached: int, armed: bool, on_ground: bool, altitude_m: float,
                was_airborne: bool) -> bool:
    """The last of ``items`` reached and the vehicle down or disarmed; or disarmed down after flying.

    ``on_ground``: resting on the ground plane; below :data:`AIRBORNE_M` counts as down too.
    """
    down = on_ground or altitude_m < AIRBORNE_M
    if items and reached >= items - 1 and (down or not armed):
        return True
    return was_airborne and not armed and down


class FlightCheck:
    """The clock's own looks (module docstring): every ``every`` steps after ``start``, up to step ``final``.

    Parameters
    ----------
    start : int
        The step the clock stands at when asked (looked at by the asker already).
    final : int
        The clock stands there at the latest (the asker's time limit).
    every : int
        Steps between two looks (> 0).
    items : int
        The mission's items.
    airborne : bool
        Whether the asker has seen the vehicle flying already.
    """

    def __init__(self, start: int, final: int, every: int, items: int, airborne: bool) -> None:
        if every <= 0:
            raise ValueError("a flight check needs every > 0 steps")
        self.start, self.final, self.every, self.items = int(start), int(final), int(every), int(items)
        self.airborne = bool(airborne)
        self.over = False
        self.looks = 0

    def first(self) -> int:
        """The first step to stand still at (to look, or the final one)."""
        return min(self.start + self.every, self.final)

    def look(self, seq: int, altitude_m: float, on_ground: bool, reached: int, armed: bool) -> int | None:
        """Look at step ``seq``: None to stand there (the flight is over, or the final step), else the next step
        to look at."""
        self.looks += 1
        if altitude_m > AIRBORNE_M:  # as sitl.api.Vehicle notes it at each look
            self.airborne = True
        if flight_over(self.items, reached, armed, on_ground, altitude_m, self.airborne):
            self.over = True
            return None
        if seq >= self.final:
            return None
        return min(seq + self.every, self.final)
