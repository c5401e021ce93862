"""What the vehicle holds for later: the mission (and how far along it is), the rally points, the geofence.

Each upload replaces its part whole or not at all (the part in force is
untouched by a refusal), as PX4's mission manager stores a mission, a fence or
rally points only once the whole transfer is valid. A mission is checked
against the capability (:mod:`controller.autopilot.mission.validate`) and the
geofence before it is taken; a mission replaced while it is flown leaves the
vehicle holding (a new mission is never flown unasked), which is the
:attr:`Store.on_replaced_in_flight` callback's business.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from controller.autopilot.fence import Fence, FenceError
from controller.autopilot.mission.capability import Capability
from controller.autopilot.mission.validate import MissionError, flown_targets, validate
from controller.autopilot.modes.base import MissionProgress
from controller.autopilot.settings import FlightSettings
from controller.model.enums import Result, Severity
from controller.model.state import POS
from controller.transport.wire import FenceRequest, MissionRequest, RallyRequest, Reply

__all__ = ["Store"]


class Store:
    """The mission progress, rally points and fence, and their uploads (module docstring).

    Parameters
    ----------
    capability : Capability
        What the vehicle flies and the limits of what it stores.
    event : callable
        ``(severity, text)``: the event sink.
    """

    def __init__(self, capability: Capability, event: Callable[[Severity, str], None]) -> None:
        self.capability = capability
        self.event = event
        self.progress = MissionProgress()
        self.rally: tuple[tuple[float, float, float], ...] = ()  # NED about home, m
        self.fence = Fence()

    def fenced(self, settings: FlightSettings) -> bool:
        """A fence zone or one of PX4's distance limits is in force."""
        return not self.fence.empty or settings.gf_max_hor > 0 or settings.gf_max_ver > 0

    def mission(self, req: MissionRequest, x: np.ndarray | None, settings: FlightSettings) -> tuple[Reply, bool]:
        """Take the mission, or say why not; and whether the held one was replaced (for the mode flying it)."""
        pos = x[POS] if x is not None else np.zeros(3)
        try:
            m = validate(req, pos, self.capability)
        except MissionError as exc:
            return Reply(exc.result, exc.text), False
        except (TypeError, ValueError, AttributeError) as exc:
            return Reply(Result.INVALID, f"malformed mission: {exc}"), False
        targets = flown_targets(m.items, pos)
        hit = self.fence.first_breach([p for _, p in targets], settings.gf_max_hor, settings.gf_max_ver) \
            if targets else None
        if hit is not None:
            item = m.items[targets[hit[0]][0]]
            return Reply(Result.DENIED, f"item seq {item.seq} is outside the geofence ({hit[1]})"), False
        p = self.progress
        p.mission_id = m.mission_id
        p.reached = -1
        if not m.items:
            p.mission = None
            p.current = -1
            self.event(Severity.INFO, "mission cleared")
        else:
            p.mission = m
            p.current = 0
            self.event(Severity.INFO, f"mission {m.mission_id} accepted: {len(m.items)} items")
        return Reply(Result.ACCEPTED, f"{len(m.items)} items"), True

    def rally_points(self, req: RallyRequest) -> Reply:
        """Replace the rally points whole (RTL returns to the closest of them and home), or say why not."""
        lim = self.capability.limits
        for i, (n, e, d) in enumerate(req.points):
            if not all(math.isfinite(v) for v in (n, e, d)):
                return Reply(Result.INVALID, f"rally point {i + 1}: not finite")
            if math.hypot(n, e) > lim.max_range_m:
                return Reply(Result.INVALID, f"rally point {i + 1}: {math.hypot(n, e):.0f} m from home, "
                             f"at most {lim.max_range_m:.0f} m")
            if -d > lim.max_altitude_m:
                return Reply(Result.INVALID, f"rally point {i + 1}: {-d:.0f} m above home, at most "
                             f"{lim.max_altitude_m:.0f} m")
        self.rally = tuple(tuple(float(v) for v in p) for p in req.points)
        self.event(Severity.INFO, f"{len(req.points)} rally points" if req.points else "rally points cleared")
        return Reply(Result.ACCEPTED, f"{len(req.points)} rally points")

    def geofence(self, req: FenceRequest) -> Reply:
        """Replace the geofence whole, or say why not (the fence in force is then untouched)."""
        try:
            fence = Fence.build(req.zones, req.return_ned, self.capability.limits.max_range_m)
        except FenceError as exc:
            return Reply(Result.INVALID, exc.text)
        self.fence = fence
        self.event(Severity.INFO, f"geofence: {len(fence.zones)} zones" if fence.zones else "geofence cleared")
        return Reply(Result.ACCEPTED, f"{len(fence.zones)} zones")
