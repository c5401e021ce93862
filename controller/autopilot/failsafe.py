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
position estimate      ``COM_POS_FS_EPH``    5 m          the mode cannot run (:data:`MODE_NEEDS`): position
invalid                (``COM_VEL_FS_EVH``,  (1 m/s, 1 s,  mode -> altitude mode (``COM_POSCTL_NAVL`` 0) or
                       ``COM_POS_FS_DELAY``, 0)           land; any other -> return -> land -> descend
                       ``COM_POSCTL_NAVL``)               (:data:`FALLBACK_CHAIN`); no attitude: terminate
=====================  ====================  ===========  =================================================

The estimate (:meth:`Failsafes.bind_estimator`: the estimator's
:class:`~controller.estimation.health.EstimatorHealth`) is checked as PX4
v1.15's commander checks it (``HealthAndArmingChecks/checks/estimatorCheck.cpp``):
the horizontal position, velocity and global position are invalid when the
estimator says so, when it is older than ``COM_POS_FS_DELAY``, or when their
accuracy exceeds ``COM_POS_FS_EPH`` / ``COM_VEL_FS_EVH`` (2.5 times that
while valid; valid again after 1 s good: ``checkPosVelValidity``); the
altitude when it is not valid; and, in the first 30 s after takeoff (until
5 m/s), two seconds of GNSS velocity and position test ratios both over 1 is
a navigation failure ("Navigation failure! Land and recalibrate sensors").
A flying mode whose requirements (PX4's ``ModeUtil/mode_requirements.cpp``)
are not met falls back as PX4's ``failsafe.cpp`` ``checkModeFallback`` and
``framework.cpp`` fall back (a climb is never among them), with a STATUSTEXT
saying what was lost. The commander refuses a mode switch the estimate
cannot carry (``ModeContext.position_valid``, set here, is its
``Need.POSITION``; PX4: "currently not available"). Departures: the fallback holds until the
user picks another mode (PX4 returns to the mode when the estimate comes
back, which may be an estimate just reset onto the sensor that failed);
OFFBOARD needs a local position (its setpoints go through the position
controller) and TRACK, which PX4 has not, as much; terminate is PX4's
(motors off): with no attitude no mode can fly.

Departure: PX4's terminate stops the motors wherever the vehicle is; here it
disarms only on the ground and lands in the air (a simulator user asking
for a fence should not lose the vehicle to it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from controller.autopilot.fence import Fence
from controller.autopilot.modes.base import Transition
from controller.autopilot.settings import failsafe_mode
from controller.model.enums import Mode, Severity, StatusFlag

__all__ = ["Failsafes", "CHECK_S", "MODE_NEEDS", "FALLBACK_CHAIN", "EstimateChecks"]

CHECK_S = 0.1  # s, simulated: how often the failsafes look
_SERIOUS = {Mode.HOLD: 1, Mode.RTL: 2, Mode.LAND: 3, Mode.DESCEND: 4, Mode.DISARMED: 5}

# ---- the estimate ---------------------------------------------------------------------------------------
ATTITUDE, ALTITUDE, POSITION, POSITION_RELAXED, GLOBAL = (
    "attitude", "altitude", "local position", "local position (no accuracy check)", "global position")
_A, _Z, _P, _PR, _G = ATTITUDE, ALTITUDE, POSITION, POSITION_RELAXED, GLOBAL
#: What each flying mode needs of the estimate (PX4 v1.15 ModeUtil/mode_requirements.cpp, multicopter).
MODE_NEEDS: dict[Mode, frozenset[str]] = {
    Mode.TAKEOFF: frozenset({_A, _Z, _P}),
    Mode.MISSION: frozenset({_A, _Z, _P, _G}),
    Mode.HOLD: frozenset({_A, _Z, _P, _G}),
    Mode.RTL: frozenset({_A, _Z, _P, _G}),
    Mode.ORBIT: frozenset({_A, _Z, _P}),
    Mode.LAND: frozenset({_A, _Z, _PR}),
    Mode.POSITION: frozenset({_A, _Z, _PR}),
    Mode.ALTITUDE: frozenset({_A, _Z}),
    Mode.OFFBOARD: frozenset({_A, _Z, _P}),  # departure: module docstring
    Mode.FOLLOW: frozenset({_A, _Z, _P}),
    Mode.TRACK: frozenset({_A, _Z, _P}),
    Mode.DESCEND: frozenset({_A}),
}
#: Where a mode that cannot run goes (failsafe.cpp checkModeFallback, then framework.cpp's fall-through).
POSCTL_FALLBACK = {0: Mode.ALTITUDE, 1: Mode.LAND}  # COM_POSCTL_NAVL
FALLBACK_CHAIN = (Mode.RTL, Mode.LAND, Mode.DESCEND)
TERMINATE = Mode.DISARMED  # no attitude: flight termination, motors off
NAV_TEST_WINDOW_S = 30.0  # s after takeoff (or until 5 m/s) the navigation test runs, PX4's
NAV_TEST_FAIL_S = 2.0  # s of both ratios failing: navigation failure
NAV_TEST_SPEED = 5.0  # m/s


@dataclass
class _Validity:
    """``checkPosVelValidity``'s state: valid, and when it last failed."""

    valid: bool = True
    last_fail: float = -math.inf

    def check(self, t: float, data_valid: bool, accuracy: float, required: float, stale: bool) -> bool:
        limit = required * 2.5 if self.valid else required
        passing = data_valid and not stale and accuracy < limit
        if passing:
            if not self.valid and t > self.last_fail + 1.0:
                self.valid = True
        else:
            self.valid = False
            self.last_fail = t
        return self.valid


class EstimateChecks:
    """PX4 commander's estimator checks (module docstring): which requirements the estimate meets now."""

    def __init__(self) -> None:
        self.lpos, self.lpos_relaxed, self.lvel, self.gpos = _Validity(), _Validity(), _Validity(), _Validity()
        self.nav_failed = False
        self.nav_passed = False
        self.t_innov_pass = -math.inf
        self.t_innov_fail = -math.inf
        self.met: frozenset[str] = frozenset({_A, _Z, _P, _PR, _G})
        self.why = ""

    def update(self, t: float, h, s, armed: bool, takeoff_t: float | None, speed_xy: float,
               events: list) -> frozenset[str]:
        """The requirements met by health ``h`` at ``t`` (``s`` the settings); the navigation test's events."""
        if not armed:
            self.nav_failed = self.nav_passed = False
        elif not self.nav_passed:
            vel, pos = h.vel_test_ratio, h.pos_test_ratio
            if vel < 1.0 and pos < 1.0:  # NaN: the source is off, neither passing nor failing
                self.t_innov_pass = t
                long_enough = takeoff_t is not None and t > takeoff_t + NAV_TEST_WINDOW_S
                if t > self.t_innov_fail + 10.0 and (long_enough or speed_xy > NAV_TEST_SPEED):
                    self.nav_passed, self.nav_failed = True, False
            elif vel >= 1.0 and pos >= 1.0:
                self.t_innov_fail = t
                if t > self.t_innov_pass + NAV_TEST_FAIL_S and not self.nav_failed:
                    self.nav_failed = True
                    events.append((Severity.EMERGENCY, "Navigation failure! Land and recalibrate sensors"))
        stale = h.since_imu > s.pos_fs_delay
        eph_limit = math.inf if s.pos_fs_eph < 0 else s.pos_fs_eph
        xy = h.xy_valid and not self.nav_failed
        v_xy = h.v_xy_valid and not self.nav_failed
        met = set()
        if h.attitude_valid and not stale:
            met.add(_A)
        if h.z_valid and not stale:
            met.add(_Z)
        if self.lpos.check(t, xy, h.eph, eph_limit, stale):
            met.add(_P)
        if self.lpos_relaxed.check(t, xy, h.eph, math.inf, stale):
            met.add(_PR)
        lvel = self.lvel.check(t, v_xy, h.evh, s.vel_fs_evh, stale)
        if self.gpos.check(t, h.global_valid and not self.nav_failed, h.eph, eph_limit, stale):
            met.add(_G)
        if not lvel:
            met.discard(_P)  # the position modes need the velocity too
        words = []
        if _A not in met:
            words.append(f"no IMU sample for {h.since_imu:.1f} s" if h.since_imu >= 1.0 else "no attitude")
        else:
            if self.nav_failed:
                words.append("navigation failure")
            if not h.xy_valid:
                words.append(f"horizontal position not fused for {h.since_gnss_pos:.1f} s")
            elif _P not in met and not self.nav_failed:
                words.append(f"eph {h.eph:.1f} m" if h.eph >= eph_limit else f"evh {h.evh:.1f} m/s"
                             if h.evh >= s.vel_fs_evh else "valid again for less than 1 s")
            if _Z not in met:
                words.append("no height")
        self.met = frozenset(met)
        self.why = ", ".join(words)
        return self.met


def fallback(mode: Mode, met: frozenset[str], s) -> Mode:
    """The mode to fly when ``mode`` cannot run on the estimate (``met``: the requirements it meets)."""
    if MODE_NEEDS.get(mode, frozenset()) <= met:
        return mode
    if mode == Mode.POSITION:
        alt = POSCTL_FALLBACK.get(int(s.posctl_navl), Mode.ALTITUDE)
        if MODE_NEEDS[alt] <= met:
            return alt
    for m in FALLBACK_CHAIN:
        if MODE_NEEDS[m] <= met:
            return m
    return TERMINATE


@dataclass
class _Battery:
    remaining: float = 1.0
    level: int = 0  # 0 fine, 1 low, 2 critical, 3 emergency (announced so far)


class Failsafes:
    """The checks (module docstring); :meth:`check` returns the transition to make, or None."""

    def __init__(self, store) -> None:
        self._store = store  # controller.autopilot.store.Store: the fence in force
        self.estimate = EstimateChecks()
        self.health_source: Callable | None = None
        self._takeoff_t: float | None = None
        self.battery = _Battery()
        self.gcs_t = -math.inf  # s, simulated: the last ground-station heartbeat
        self.gcs_lost = False
        self.breached: str | None = None
        self._next = -math.inf
        self.events: list[tuple[Severity, str]] = []

    def bind_estimator(self, health: Callable) -> None:
        """Read the estimate's health with ``health()`` (the estimator's) at each check."""
        self.health_source = health

    def estimate_flags(self) -> StatusFlag:
        """The estimate's checks as the status flags the ground sees (none before an estimator is bound)."""
        if self.health_source is None:
            return StatusFlag(0)
        met, flags = self.estimate.met, StatusFlag(0)
        for need, flag in ((POSITION, StatusFlag.POSITION_INVALID), (GLOBAL, StatusFlag.GLOBAL_POSITION_INVALID),
                           (ALTITUDE, StatusFlag.ALTITUDE_INVALID), (ATTITUDE, StatusFlag.ATTITUDE_INVALID)):
            if need not in met:
                flags |= flag
        return flags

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
                target = failsafe_mode("GF_ACTION", action)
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
            target = failsafe_mode("NAV_DLL_ACT", act)
            self.events.append((Severity.CRITICAL, f"data link lost for {s.dl_loss_s:g} s"
                                + (f": {target.name.lower()}" if flying and target is not None else "")))
            if flying and target is not None:
                wanted.append((target, "data link lost"))
        if self.health_source is not None:
            self._check_estimate(t, ctx, mode, flying, wanted)
        if self.health_source is not None:  # a failsafe's mode must run on the estimate too
            wanted = [(fallback(m, self.estimate.met, s) if m in MODE_NEEDS else m, why) for m, why in wanted]
        wanted = [(m, why) for m, why in wanted if m != mode and not (m == Mode.LAND and mode == Mode.ARMED)
                  and not (mode in (Mode.LAND, Mode.DESCEND) and _SERIOUS.get(m, 0) <= _SERIOUS[mode])]
        if not wanted:
            return None
        target, why = max(wanted, key=lambda w: _SERIOUS[w[0]])
        return Transition(target, why=why)

    def _check_estimate(self, t: float, ctx, mode: Mode, flying: bool, wanted: list) -> None:
        """The estimate's checks; a flying mode it cannot carry asks for its fallback (module docstring)."""
        if not flying:
            self._takeoff_t = None if mode == Mode.DISARMED else self._takeoff_t
        elif self._takeoff_t is None:
            self._takeoff_t = t
        h = self.health_source()
        ctx.health = h
        speed = math.hypot(ctx.x[3], ctx.x[4]) if ctx.x is not None else 0.0
        met = self.estimate.update(t, h, ctx.settings, mode != Mode.DISARMED, self._takeoff_t, speed, self.events)
        ctx.position_valid = POSITION in met and GLOBAL in met  # the commander's Need.POSITION (transitions.py)
        if not flying or mode not in MODE_NEEDS:
            return
        target = fallback(mode, met, ctx.settings)
        if target != mode:
            lost = sorted(MODE_NEEDS[mode] - met)
            word = "terminate" if target == TERMINATE else target.name.lower()
            self.events.append((Severity.CRITICAL, f"failsafe: {', '.join(lost)} lost"
                                + (f" ({self.estimate.why})" if self.estimate.why else "") + f": {word}"))
            wanted.append((target, "estimate invalid"))
