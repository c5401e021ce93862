"""One trial's flights as they come in: its cases in order, the partial value of an objective, pruning.

A trial flies every case of the envelope with its parameters (one row per
case and tuned controller). Rows finish in any order; the trial's *prefix*
is the number of leading cases all of whose rows are in. Each time the
prefix grows by one case (never skipping one, so a run that finishes cases
in another order reaches the same decisions), the partial value of the
pruning objective over the prefix is recorded and the pruner asked; a
pruned trial stops there (its remaining flights are cancelled).
"""

from __future__ import annotations

__all__ = ["TrialFlights"]


class TrialFlights:
    """The flights of one trial (``tasks``: :func:`sitl.campaign.task.make_tasks` of its parameters)."""

    def __init__(self, number: int, params: dict, tasks: list[dict], objective, pruner=None, view=None,
                 exempt: bool = False) -> None:
        self.number, self.params, self.tasks = number, params, tasks
        self.objective, self.pruner, self.view, self.exempt = objective, pruner, view, exempt
        self.keys = [t["key"] for t in tasks]
        cases = sorted({t["case"] for t in tasks})
        self._case_keys = [[t["key"] for t in tasks if t["case"] == c] for c in cases]
        self.rows: dict[str, dict] = {}
        self.prefix = 0
        self.partial: dict[int, float] = {}
        self.pruned_at: int | None = None

    @property
    def cases(self) -> int:
        return len(self._case_keys)

    @property
    def finished(self) -> bool:
        return self.pruned_at is not None or len(self.rows) == len(self.keys)

    def outstanding(self) -> list[str]:
        """Keys of the flights not in yet."""
        return [k for k in self.keys if k not in self.rows]

    def prefix_rows(self) -> list[dict]:
        """The rows of the cases of the prefix, in case order."""
        return [self.rows[k] for keys in self._case_keys[:self.prefix] for k in keys]

    def all_rows(self) -> list[dict]:
        return [self.rows[k] for k in self.keys if k in self.rows]

    def add(self, row: dict) -> bool:
        """Take a row of this trial; True when the trial is pruned by it."""
        if self.pruned_at is not None or row["key"] not in self.keys:
            return False
        self.rows[row["key"]] = row
        while self.prefix < self.cases and all(k in self.rows for k in self._case_keys[self.prefix]):
            self.prefix += 1
            self.partial[self.prefix] = self.objective.value(self.prefix_rows())
            if self.prefix < self.cases and self._should_prune():
                self.pruned_at = self.prefix
                return True
        return False

    def _should_prune(self) -> bool:
        if self.pruner is None or self.exempt:
            return False
        me = next(t for t in self.view.get_trials_of_number(self.number))
        return bool(self.pruner.prune(self.view, self.view.frozen(me, self.partial)))
