"""MISSION (PX4's AUTO.MISSION): fly the held mission from an item, report items reached, HOLD or land at the end."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.autopilot.mission.plan import plan_mission
from controller.autopilot.mission.validate import MissionError
from controller.autopilot.modes.base import ModeError, PlannedMode, Touchdown, Transition
from controller.model.enums import Mode, Result, Severity

__all__ = ["MissionMode", "MissionStart"]


@dataclass(frozen=True)
class MissionStart:
    """Fly the mission from item ``index``; ``on_ground``: from rest on the ground (climbs first if needed);
    ``restart``: the items reached so far are forgotten (MISSION_START; not for a change of current item)."""

    index: int
    on_ground: bool = False
    restart: bool = True


class MissionMode(PlannedMode):
    """The mission's :class:`~controller.autopilot.mission.plan.FlightPlan` from an item (its module's rules).

    Progress lives in the context's :class:`~controller.autopilot.modes.base.MissionProgress`
    so that it outlives the mode (a paused mission resumes at its current item):
    an item is *reached* when the plan has reached it and the vehicle is within
    ``NAV_ACC_RAD`` horizontally and ``NAV_MC_ALT_RAD`` vertically of it (PX4's
    acceptance radius; a vehicle still off when the plan moves past the item
    is reported passing it, with how far off), one event per MAVLink seq (a
    waypoint and its hold, split by the adapter, give one), and the current
    item moves on when the previous one is *done*. A mission without LAND
    ends in HOLD; one with LAND ends at touchdown, ARMED on the ground; one
    with RETURN_TO_LAUNCH in RTL; one with LOITER_UNLIM does not end.
    """

    mode = Mode.MISSION

    def activate(self, t, ref, params: MissionStart) -> None:
        progress = self.ctx.progress
        if progress.mission is None or not progress.mission.items:
            raise ModeError(Result.DENIED, "no mission")
        try:
            plan = plan_mission(progress.mission, params.index, t, ref, params.on_ground, self.ctx.settings,
                                self.ctx.capability.limits)
        except MissionError as exc:
            raise ModeError(exc.result, exc.text) from None
        if params.restart:
            progress.reached = -1
        self.fly(plan)
        self._next_reached = 0
        self._next_done = 0
        if plan.timeline:
            progress.current = plan.timeline[0].index

    def progress(self, t: float) -> None:
        tl = self.plan.timeline
        while self._next_reached < len(tl) and tl[self._next_reached].t_reached <= t:
            k = self._next_reached
            off = self._offset(tl[k].t_reached)
            if off is not None:  # the vehicle is not there (yet): PX4's acceptance radius
                if not (k + 1 < len(tl) and tl[k + 1].t_reached <= t):
                    break
                self.ctx.event(Severity.WARNING, f"item {self._seq(tl[k].index)} passed {off:.1f} m off")
            self._reach(tl[k].index)
            self._next_reached += 1
        while self._next_done < len(tl) and tl[self._next_done].t_done <= t:
            self._next_done += 1
        if self._next_done < len(tl):
            self.ctx.progress.current = tl[self._next_done].index
        return None

    def _offset(self, t_item: float) -> float | None:
        """None when the vehicle is within ``NAV_ACC_RAD`` (horizontal) and ``NAV_MC_ALT_RAD`` (vertical) of
        where the plan reaches the item at ``t_item``; else how far off it is (m)."""
        x = self.ctx.x
        if x is None or not math.isfinite(t_item):
            return None
        at = self.plan.trajectory.sample(t_item)[0:3]
        d = np.asarray(x[0:3], dtype=float) - at
        s = self.ctx.settings
        if math.hypot(d[0], d[1]) <= s.accept_radius and abs(d[2]) <= s.accept_alt:
            return None
        return float(np.linalg.norm(d))

    def _seq(self, index: int) -> int:
        items = self.ctx.progress.mission.items if self.ctx.progress.mission is not None else ()
        return items[index].seq if 0 <= index < len(items) else index

    def _reach(self, index: int) -> None:
        progress = self.ctx.progress
        items = progress.mission.items if progress.mission is not None else ()
        seq = items[index].seq if 0 <= index < len(items) else index
        prev = progress.reached
        progress.reached = index
        if 0 <= prev < len(items) and items[prev].seq == seq:
            return  # two items from one MAVLink item (a waypoint and its hold): one event
        self.ctx.event(Severity.INFO, f"reached item {seq}")

    def _reach_the_rest(self) -> None:
        tl = self.plan.timeline
        while self._next_reached < len(tl):
            self._reach(tl[self._next_reached].index)
            self._next_reached += 1

    def plan_ended(self, t: float) -> Transition:
        self._reach_the_rest()
        if self.plan.then is not None:  # a RETURN_TO_LAUNCH item
            return Transition(self.plan.then, why="mission item")
        self.ctx.event(Severity.INFO, "mission finished")
        return Transition(Mode.HOLD)

    def touched_down(self, t: float) -> Transition:
        self.ctx.event(Severity.INFO, "touchdown")
        self._reach_the_rest()
        self.ctx.event(Severity.INFO, "mission finished")
        return Transition(Mode.ARMED, Touchdown(t))
