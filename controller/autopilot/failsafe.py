"""The failsafes PX4 users count on: geofence, battery, data link; each on simulated time, each said in words.

Checked by the autopilot every :data:`CHECK_S` of simulated time while
flying (the offboard and manual-control losses belong to their modes).
Each one acts once per event (a breach, a battery level, a loss) and says
so in a STATUSTEXT; when several fire together the most serious action wins
(land over return over hold). PX4's parameters and meanings:

=====================  ====================  ===========  =================================================
trigger                parameter             default      action
=====================  ====================  ===========  =================================================
geofence breach        ``GF_ACTION``         2 hold       0 none, 1 warn, 2 hold, 3 return, 4 terminate
                       (``GF_MAX_HOR_DIST``, (0, 0: off)  (on the ground: disarm; in the air: land), 5 land
                       ``GF_MAX_VER_DIST``)
battery low            ``BAT_LOW_THR``       15 %         warn
battery critical       ``BAT_CRIT_THR``      7 %          ``COM_LOW_BAT_ACT``: 0 warn, 2 land, 3 return
battery emergency      ``BAT_EMERGEN_THR``   5 %          ``COM_LOW_BAT_ACT`` 3: land
data link lost         ``COM_DL_LOSS_T``     10 s         ``NAV_DLL_ACT``: 0 off (PX4's default), 1 hold,
                                                          2 return, 3 land; regained: said
offboard lost          ``COM_OF_LOSS_T``     1 s          ``COM_OBL_RC_ACT`` (the offboard mode)
manual control lost    ``COM_RC_LOSS_T``     0.5 s        ``NAV_RCL_ACT`` (the position and altitude modes)
=====================  ====================  ===========  =================================================

Departure: PX4's terminate stops the motors wherever the vehicle is; here it
disarms only on the ground and lands in the air (a simulator user asking
for a fence should not lose the vehicle to it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller.autopilot.fence import Fence
from controller.autopilot.modes.base import Transition
from controller.model.enums import Mode, Severity

__all__ = ["Failsafes", "CHECK_S"]

CHECK_S = 0.1  # s, simulated: how often the failsafes look
_SERIOUS = {Mode.HOLD: 1, Mode.RTL: 2, Mode.LAND: 3, Mode.DISARMED: 4}
_GF = {2: Mode.HOLD, 3: Mode.RTL, 4: Mode.LAND, 5: Mode.LAND}
_DLL = {1: Mode.HOLD, 2: Mode.RTL, 3: Mode.LAND}


@dataclass
class _Battery:
    remaining: float = 1.0
    level: int = 0  # 0 fine, 1 low, 2 critical, 3 emergency (announced so far)


class Failsafes:
    """The checks (module docstring); :meth:`check` returns the transition to make, or None."""

    def __init__(self, store) -> None:
        self._store = store  # controller.autopilot.store.Store: the fence in force
        self.battery = _Battery()
        self.gcs_t = -math.inf  # s, simulated: the last ground-station heartbeat
        self.gcs_lost = False
        self.breached: str | None = None
        self._next = -math.inf
        self.events: list[tuple[Severity, str]] = []

    @property
    def fence(self) -> Fence:
        return self._store.fence

    def battery_update(self, remaining: float) -> None:
        self.battery.remaining = float(remaining)

    def heartbeat(self, t: float) -> None:
        self.gcs_t = float(t)
        if self.gcs_lost:
            self.gcs_lost = False
            self.events.append((Severity.NOTICE, "data link regained"))

    def check(self, t: float, ctx, mode: Mode, flying: bool) -> Transition | None:
        """At most every CHECK_S: the failsafe transition to take now (None: none), events in :attr:`events`."""
        if t < self._next:
            return None
        self._next = t + CHECK_S - 1e-9
        s = ctx.settings
        wanted: list[tuple[Mode, str]] = []
        if ctx.x is not None:
            why = self.fence.breach(ctx.x[0:3], s.gf_max_hor, s.gf_max_ver) if flying else None
            if why is not None and self.breached is None:
                action = int(s.gf_action)
                target = _GF.get(action)
                if action == 4 and ctx.on_ground:
                    target = Mode.DISARMED
                said = {0: "no action", 1: "warning"}.get(action, target.name.lower() if target else "")
                self.events.append((Severity.CRITICAL, f"geofence breached ({why}): {said}"))
                if target is not None:
                    wanted.append((target, "geofence"))
            self.breached = why
        b, level = self.battery, 0
        for k, thr in ((1, s.bat_low), (2, s.bat_crit), (3, s.bat_emergency)):
            if b.remaining <= thr:
                level = k
        if level > b.level:
            b.level = level
            act = int(s.low_bat_action)
            name = {1: "low", 2: "critical", 3: "emergency"}[level]
            target = None
            if level >= 2 and act == 2 or level >= 3 and act == 3:
                target = Mode.LAND
            elif level == 2 and act == 3:
                target = Mode.RTL
            self.events.append((Severity.WARNING if level == 1 else Severity.CRITICAL,
                                f"battery {name}: {100 * b.remaining:.0f} % remaining"
                                + (f": {target.name.lower()}" if target is not None and flying else "")))
            if target is not None and flying:
                wanted.append((target, f"battery {name}"))
        act = int(s.dl_loss_action)
        if act and math.isfinite(self.gcs_t) and not self.gcs_lost and t - self.gcs_t > s.dl_loss_s:
            self.gcs_lost = True
            target = _DLL.get(act)
            self.events.append((Severity.CRITICAL, f"data link lost for {s.dl_loss_s:g} s"
                                + (f": {target.name.lower()}" if flying and target is not None else "")))
            if flying and target is not None:
                wanted.append((target, "data link lost"))
        wanted = [(m, why) for m, why in wanted if m != mode and not (m == Mode.LAND and mode == Mode.ARMED)]
        if not wanted:
            return None
        target, why = max(wanted, key=lambda w: _SERIOUS[w[0]])
        return Transition(target, why=why)
