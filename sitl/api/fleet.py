"""Several vehicles with one clock, through each :class:`~sitl.api.vehicle.Vehicle`'s public interface."""

from __future__ import annotations

from typing import Callable, Sequence

from sitl.api.errors import ConditionTimeout, VehicleError
from sitl.api.predicates import describe, holds
from sitl.api.state import TrueState
from sitl.api.vehicle import Vehicle

__all__ = ["Fleet"]


class Fleet:
    """Several vehicles with one clock, each with its own processes, ports and folder.

    Parameters
    ----------
    vehicles : int or sequence of dict
        A number of vehicles alike, or one dict of ``Vehicle`` keyword
        arguments per vehicle.
    **common
        Keyword arguments of ``Vehicle`` for every vehicle (a dict's own win).

    Notes
    -----
    Index it (``fleet[0]``) or iterate; ``run_for`` runs every vehicle's clock
    by the same simulated time. A vehicle that fails to start closes the ones
    already started.

    Examples
    --------
    >>> from sitl.api import Fleet, landed, spiral_mission
    >>> with Fleet([{"controller": "se3"}, {"controller": "wang_su_repaired"}], mission=spiral_mission()) as fleet:
    ...     for v in fleet:
    ...         v.upload_mission()
    ...         v.start_mission()
    ...     fleet.run_until(lambda f: all(landed(v) for v in f), sim_timeout=300)
    """

    def __init__(self, vehicles: int | Sequence[dict], **common) -> None:
        specs = [dict(common) for _ in range(vehicles)] if isinstance(vehicles, int) else \
            [{**common, **v} for v in vehicles]
        if not specs:
            raise VehicleError("Fleet: no vehicles")
        self.vehicles: list[Vehicle] = []
        try:
            for spec in specs:
                self.vehicles.append(Vehicle(**spec))
        except BaseException:
            self.close()
            raise

    def __getitem__(self, i: int) -> Vehicle:
        return self.vehicles[i]

    def __iter__(self):
        return iter(self.vehicles)

    def __len__(self) -> int:
        return len(self.vehicles)

    def run_for(self, sim_s: float) -> list[TrueState]:
        """Run every vehicle's clock ``sim_s`` simulated seconds, all at once.

        Returns
        -------
        list of TrueState
            Each vehicle's state there, in order.

        Examples
        --------
        >>> states = fleet.run_for(10.0)
        """
        runs = [v.begin_run(sim_s) for v in self.vehicles]  # every clock request out before any wait
        for run in runs:
            run.finish()
        return [v.state for v in self.vehicles]

    def run_until(self, pred: Callable[["Fleet"], bool], sim_timeout: float, check_every: float = 0.5) -> float:
        """Run every vehicle until ``pred(fleet)`` holds, looked at every ``check_every`` simulated seconds.

        Returns
        -------
        float
            The simulated time it held at (the first vehicle's clock).

        Raises
        ------
        ConditionTimeout
            It did not hold within ``sim_timeout`` simulated seconds.

        Examples
        --------
        >>> fleet.run_until(lambda f: all(v.state.altitude_m > 2 for v in f), sim_timeout=20)
        """
        t0 = self.vehicles[0].t
        while True:
            if holds(pred, self):
                return self.vehicles[0].t
            left = t0 + sim_timeout - self.vehicles[0].t
            if left <= 1e-9:
                raise ConditionTimeout(f"run_until({describe(pred)}): still false after {sim_timeout:g} s "
                                       "of simulated time")
            self.run_for(min(check_every, left))

    def close(self) -> None:
        """Close every vehicle (all of them, even when one fails)."""
        errors = []
        for v in self.vehicles:
            try:
                v.close()
            except Exception as exc:  # pragma: no cover - close is best effort
                errors.append(exc)
        if errors:
            raise errors[0]

    def __enter__(self) -> "Fleet":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
