"""Several vehicles with one clock, through each :class:`~sitl.api.vehicle.Vehicle`'s public interface."""

from __future__ import annotations

from typing import Callable, Sequence

from sitl.api.errors import ConditionTimeout, VehicleError
from sitl.api.predicates import describe, holds
from sitl.api.state import TrueState
from sitl.api.vehicle import Vehicle

__all__ = ["Fleet"]


class Fleet:
    """Several :class:`Vehicle` s with one clock (each with its own processes, ports and folder).

    ``Fleet(3, mission=...)`` starts three alike; ``Fleet([dict(...), dict(...)])``
    one per set of keyword arguments. Index it (``fleet[0]``) or iterate;
    :meth:`run_for` runs every vehicle's clock by the same simulated time.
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
        """Run every vehicle ``sim_s`` s of simulated time (all at once); their states there."""
        runs = [v.begin_run(sim_s) for v in self.vehicles]  # every clock request out before any wait
        for run in runs:
            run.finish()
        return [v.state for v in self.vehicles]

    def run_until(self, pred: Callable[["Fleet"], bool], sim_timeout: float, check_every: float = 0.5) -> float:
        """Run all until ``pred(fleet)`` holds; raises :class:`ConditionTimeout` naming it."""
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
