"""FOLLOW (PX4's AUTO.FOLLOW_TARGET): follow a target whose position a ground station streams.

As PX4 v1.15's ``FlightTaskAutoFollowTarget`` with its ``TargetEstimator``,
every :data:`PERIOD_S` of simulated time:

1. **the target estimate** (:class:`TargetEstimator`, PX4's): an
   alpha-beta-gamma filter of position, velocity and acceleration (NED),
   predicted forward every period and corrected by each FOLLOW_TARGET
   (stamped with the time it arrived, as PX4 stamps it): a position at most
   every 0.5 s, a velocity at most every 0.1 s (a repeated value only after
   twice that), the gains from ``FLW_TGT_RS`` (taken within 0.1 .. 1; lower
   is more responsive), the acceleration saturated at 20 m/s^2;
2. **a smoothed estimate**: PX4's second-order reference model (1 rad/s,
   damping 0.7071) on the estimate's position with its velocity fed in;
3. **the course**: the heading of the smoothed velocity, taken only while
   both it and the estimate's velocity exceed 1 m/s (north until then);
4. **the orbit angle** round the target, driven to course + ``FLW_TGT_FA``
   (0 in front, clockwise, 180 behind) at most ``FLW_TGT_MAX_VEL`` /
   ``FLW_TGT_DST`` rad/s with PX4's braking curve (2 m/s^2 and 4 m/s^3 over
   the distance);
5. **the follow point**: ``FLW_TGT_DST`` from the smoothed target at the
   orbit angle, ``FLW_TGT_HT`` above home (``FLW_TGT_ALT_M`` 0; 1, above the
   terrain, is the same here: without a distance sensor PX4 measures from
   home too) or above the target (2); its velocity the target's plus the
   orbit's tangential one, its acceleration the orbit's; more than 3 m from
   that height, only the height is flown first (PX4's
   ``ALT_ACCEPTANCE_THRESHOLD``); under 1 m above home, a 0.5 m/s climb
   with no horizontal motion (PX4's emergency ascent);
6. **the heading**: towards the smoothed target from where the vehicle is
   (kept when nearer than 1 m), its rate fed forward.

The follow point and heading become the reference as OFFBOARD's setpoints
do, through :class:`controller.trajectory.shaper.Shaper` (position with its
velocity and acceleration fed forward; speed ``MPC_XY_VEL_MAX``,
acceleration ``MPC_ACC_HOR``, yaw rate ``MPC_YAWRAUTO_MAX``), so it is
smooth to snap.

**Entry.** Accepted with no target known, as PX4 accepts it (MAVSDK's
``follow_me`` sends FOLLOW_TARGET only once the HEARTBEAT shows this mode):
until a target is estimated the vehicle brakes and holds where it is,
facing as it was (PX4's zero velocity setpoint). The estimator starts
afresh on entry (PX4 starts it with the flight task); a FOLLOW_TARGET that
came before, within 3 s, is its first measurement.

**Losing the stream**, as PX4 v1.15 does (read in its source): the
``TargetEstimator`` predicts on for :data:`STALE_S` (3 s,
``GPS_MESSAGE_STALE_TIMEOUT_MS``) after the last FOLLOW_TARGET, along its
last velocity and acceleration; once ``is_stale`` it zeroes velocity and
acceleration every update and keeps the position, so the estimate stands
still at the last predicted position and stays ``valid`` (only non-finite
states reset it). ``FlightTaskAutoFollowTarget`` follows any valid estimate,
so the vehicle comes to rest ``FLW_TGT_DST`` from that point at the follow
angle of the last course (the course freezes under 1 m/s), at the follow
height, facing it; the commander's mode requirements for
AUTO.FOLLOW_TARGET name no target stream, so there is no failsafe and no
mode change: it stays in FOLLOW until told otherwise, and a new
FOLLOW_TARGET resumes the following. Departure: a STATUSTEXT says the
target is lost (and found again); PX4 says nothing.

Departures, one line each: the orbit angle starts at the vehicle's own
bearing from the target (PX4 starts it at 0, north of the target, wherever
the vehicle is), so the join swings round from where the vehicle is; the
angle's rate is acceleration-limited (PX4's jerk limit is left to the
Shaper, which bounds jerk and snap itself); while the height is flown first
the horizontal position held is where that began (PX4 re-takes the measured
one each cycle); sticks under ``COM_RC_STICK_OV`` are not read (PX4 adjusts
height, distance and angle with them); no gimbal is pointed.
"""

from __future__ import annotations

import math

import numpy as np

from controller.autopilot.modes.base import FlightMode, Transition
from controller.model.enums import Mode, Severity
from controller.model.state import POS, VEL
from controller.trajectory.shaper import POSITION, VELOCITY, Shaper

__all__ = ["Follow", "TargetEstimator", "PERIOD_S", "STALE_S"]

PERIOD_S = 0.02  # s: the follow pipeline's period (PX4's flight tasks run at 50 Hz or more)
STALE_S = 3.0  # s, PX4's GPS_MESSAGE_STALE_TIMEOUT_MS: no FOLLOW_TARGET this long, the estimate stops moving
POS_FUSION_S = 0.5  # s, PX4's MINIMUM_TIME_BETWEEN_POS_FUSIONS_MS
VEL_FUSION_S = 0.1  # s, PX4's MINIMUM_TIME_BETWEEN_VEL_FUSIONS_MS
ACC_SATURATION = 20.0  # m/s^2, PX4's ACCELERATION_SATURATION
FILTER_W = 1.0  # rad/s, PX4's TARGET_POS_VEL_FILTER_NATURAL_FREQUENCY
FILTER_ZETA = 0.7071  # PX4's TARGET_POS_VEL_FILTER_DAMPING_RATIO
COURSE_DEADZONE = 1.0  # m/s, PX4's TARGET_SPEED_DEADZONE_FOR_ORIENTATION_TRACKING
ORBIT_ACC = 2.0  # m/s^2, PX4's ORBIT_TRAJECTORY_MAX_ACCELERATION (over the distance: rad/s^2)
ORBIT_JERK = 4.0  # m/s^3, PX4's ORBIT_TRAJECTORY_MAX_JERK
ALT_ACCEPTANCE = 3.0  # m, PX4's ALT_ACCEPTANCE_THRESHOLD
MIN_YAW_DISTANCE = 1.0  # m, PX4's MINIMUM_DISTANCE_TO_TARGET_FOR_YAW_CONTROL
SAFETY_ALTITUDE = 1.0  # m above home, PX4's MINIMUM_SAFETY_ALTITUDE
EMERGENCY_ASCENT = 0.5  # m/s, PX4's EMERGENCY_ASCENT_SPEED
TRACK_TARGET_ALT = 2  # FLW_TGT_ALT_M: 3-D tracking of the target's altitude

_NAN3 = np.full(3, math.nan)


class TargetEstimator:
    """PX4's ``TargetEstimator``: an alpha-beta-gamma filter of the target's position, velocity, acceleration.

    ``update(t, sample, responsiveness)`` once per period: predict to ``t``, fuse ``sample``
    (``(t_arrived, pos_ned, vel_ned)`` or None) if it is new, zero the motion once stale. NaN until the
    first measurement; :attr:`valid` when finite.
    """

    def __init__(self) -> None:
        self.pos, self.vel, self.acc = _NAN3.copy(), _NAN3.copy(), _NAN3.copy()
        self.t = math.nan  # the last update
        self.last_sample_t = -math.inf  # arrival of the last FOLLOW_TARGET measured
        self._pos_fused_t = self._vel_fused_t = -math.inf
        self._pos_old, self._vel_old = _NAN3.copy(), _NAN3.copy()

    @property
    def valid(self) -> bool:
        return bool(np.all(np.isfinite(self.pos)) and np.all(np.isfinite(self.vel)) and np.all(np.isfinite(self.acc)))

    def stale(self, t: float) -> bool:
        return t - self.last_sample_t >= STALE_S

    @staticmethod
    def _gains(responsiveness: float) -> tuple[float, float, float, float, float]:
        r = min(max(responsiveness, 0.1), 1.0)
        bp = r ** (1.0 / 3.0)
        bv = 0.9 * bp
        return (1.0 - bp ** 3, 1.5 * (1.0 - bp) ** 2 * (1.0 + bp), 0.5 * (1.0 - bp) ** 3,
                1.0 - bv * bv, (1.0 - bv) ** 2)

    def _fusable(self, now: float, value: np.ndarray, old: np.ndarray, fused_t: float, min_dt: float) -> bool:
        changed = not np.all(np.isfinite(old)) or float(np.linalg.norm(value - old)) > 2.0 * np.finfo(np.float32).eps
        return bool(np.all(np.isfinite(value)) and now - fused_t > min_dt and (changed or now - fused_t > 2.0 * min_dt))

    def update(self, t: float, sample: tuple[float, np.ndarray, np.ndarray] | None, responsiveness: float) -> None:
        dt = min(max(t - self.t, 1e-3), 2.0) if math.isfinite(self.t) else 0.0
        self.t = t
        if np.all(np.isfinite(self.vel)):  # predict
            self.pos = self.pos + self.vel * dt + 0.5 * self.acc * dt * dt
        if np.all(np.isfinite(self.acc)):
            self.vel = self.vel + self.acc * dt
        if sample is not None and sample[0] > self.last_sample_t and sample[0] > self._pos_fused_t:
            self._measure(t, *sample, self._gains(responsiveness))
        if self.stale(t) and self.valid:  # keep the last position, stop moving it
            self.vel, self.acc = np.zeros(3), np.zeros(3)
        if not self.valid and math.isfinite(self.last_sample_t):
            self.__init__()

    def _measure(self, now: float, ts: float, pos: np.ndarray, vel: np.ndarray, gains) -> None:
        gp, hp, kp, gv, hv = gains
        if not math.isfinite(self.last_sample_t):  # the first: start from it
            self.pos, self.vel, self.acc = pos.copy(), vel.copy() if np.all(np.isfinite(vel)) else np.zeros(3), \
                np.zeros(3)
            self._pos_old, self._vel_old = pos.copy(), vel.copy()
        self.last_sample_t = ts
        if self._fusable(now, pos, self._pos_old, self._pos_fused_t, POS_FUSION_S):
            h = min(max(ts - self._pos_fused_t, 1e-3), 20.0)
            self._pos_fused_t = ts
            e = pos - self.pos
            self.pos = self.pos + gp * e
            self.vel = self.vel + hp / h * e
            self.acc = self.acc + 2.0 * kp / (h * h) * e
            self._pos_old = pos.copy()
        if self._fusable(now, vel, self._vel_old, self._vel_fused_t, VEL_FUSION_S):
            h = min(max(ts - self._vel_fused_t, 1e-3), 20.0)
            self._vel_fused_t = ts
            e = vel - self.vel
            self.vel = self.vel + gv * e
            self.acc = self.acc + hv / h * e
            self._vel_old = vel.copy()
        n = float(np.linalg.norm(self.acc))
        if n > ACC_SATURATION:
            self.acc = self.acc * (ACC_SATURATION / n)


def _braking_rate(e: float, acc: float, jerk: float) -> float:
    """PX4's ``computeMaxSpeedFromDistance`` to a stop: the fastest rate that still stops within ``e``."""
    b = 4.0 * acc * acc / jerk
    return 0.5 * (-b + math.sqrt(b * b + 8.0 * acc * abs(e)))


class Follow(FlightMode):
    """Follow the streamed target (module docstring)."""

    mode = Mode.FOLLOW

    def activate(self, t, ref, params: None = None) -> None:
        s = self.ctx.settings
        self.shaper = Shaper(t, ref, speed_max=s.max_speed, acc_max=s.acc_max, yaw_rate_max=s.yaw_rate_max)
        self.shaper.set_target(VELOCITY, np.zeros(3))  # brake and hold until a target is known
        self.estimator = TargetEstimator()
        self._start_t = t
        self._next_t = self._last_t = t
        self._smooth: tuple[np.ndarray, np.ndarray] | None = None  # the reference model's position, velocity
        self._course = 0.0  # rad, the target's course (north until it moves)
        self._orbit: list[float] | None = None  # [angle rad (unwrapped), rate rad/s]
        self._alpha = 0.0  # rad/s^2, the orbit angle's acceleration this period
        self._climb_ne: np.ndarray | None = None  # where the height began to be flown first
        self._yaw: float | None = None
        self._lost = False
        self.point: np.ndarray | None = None  # the follow point (NED, m)

    @property
    def trajectory(self):
        return self.shaper

    @property
    def target_ned(self):
        return None if self.point is None else tuple(float(v) for v in self.point)

    @property
    def target_estimate(self) -> np.ndarray | None:
        """The smoothed target position (NED, m) the vehicle follows, None before one is known."""
        return None if self._smooth is None else self._smooth[0].copy()

    def phase(self, t: float) -> str:
        if self._smooth is None:
            return "waiting"
        if self._lost:
            return "lost"
        return "climb" if self._climb_ne is not None else "follow"

    def update(self, t: float, on_ground: bool) -> Transition | None:
        if t + 1e-9 < self._next_t:
            return None
        h, self._last_t = t - self._last_t, t
        self._next_t = t + PERIOD_S
        ctx, s = self.ctx, self.ctx.settings
        ft = ctx.follow_target
        sample = None
        if ft is not None and ft.t > self._start_t - STALE_S:
            sample = (ft.t, np.asarray(ft.value.pos_ned, dtype=float), np.asarray(ft.value.vel_ned, dtype=float))
        est = self.estimator
        est.update(t, sample, s.follow_responsiveness)
        if not est.valid:
            return None
        self._say_lost(est.stale(t))
        self._smooth_step(h)
        self._course_step(est.vel)
        x = ctx.x
        self._orbit_step(h, x)
        self._fly(x)
        return None

    # ------------------------------------------------------------------ the pipeline
    def _say_lost(self, stale: bool) -> None:
        if stale and not self._lost:
            self.ctx.event(Severity.WARNING, f"follow target lost (no FOLLOW_TARGET for {STALE_S:g} s): holding by "
                                             "its last estimated position")
        elif not stale and self._lost:
            self.ctx.event(Severity.INFO, "follow target: FOLLOW_TARGET again, following")
        self._lost = stale

    def _smooth_step(self, h: float) -> None:
        """PX4's second-order reference model on the estimate's position, its velocity fed in (semi-implicit)."""
        est = self.estimator
        if self._smooth is None:
            self._smooth = (est.pos.copy(), est.vel.copy())
            return
        p, v = self._smooth
        a = FILTER_W * FILTER_W * (est.pos - p) + 2.0 * FILTER_ZETA * FILTER_W * (est.vel - v)
        v = v + a * h
        self._smooth = (p + v * h, v)

    def _course_step(self, vel_raw: np.ndarray) -> None:
        v = self._smooth[1]
        if math.hypot(v[0], v[1]) >= COURSE_DEADZONE and math.hypot(vel_raw[0], vel_raw[1]) >= COURSE_DEADZONE:
            self._course = math.atan2(v[1], v[0])

    def _orbit_step(self, h: float, x: np.ndarray) -> None:
        """The orbit angle towards course + FLW_TGT_FA, rate and acceleration limited, PX4's braking curve."""
        s = self.ctx.settings
        dist = s.follow_distance
        p = self._smooth[0]
        if self._orbit is None:  # departure: from the vehicle's own bearing (PX4: 0, north of the target)
            dn, de = x[0] - p[0], x[1] - p[1]
            self._orbit = [math.atan2(de, dn) if math.hypot(dn, de) > 1e-6 else 0.0, 0.0]
        angle, rate = self._orbit
        goal = angle + math.remainder(self._course + math.radians(s.follow_angle) - angle, 2.0 * math.pi)
        acc, jerk, vmax = ORBIT_ACC / dist, ORBIT_JERK / dist, s.follow_max_vel / dist
        e = goal - angle
        want = math.copysign(min(_braking_rate(e, acc, jerk), vmax), e)
        alpha = max(-acc, min(acc, (want - rate) / h)) if h > 0 else 0.0
        rate += alpha * h
        angle += rate * h
        self._orbit = [angle, rate]
        self._alpha = alpha

    def _fly(self, x: np.ndarray) -> None:
        """The follow point, its rates and the heading to the Shaper (steps 5 and 6)."""
        ctx, s = self.ctx, self.ctx.settings
        p, v = self._smooth
        angle, rate = self._orbit
        dist = s.follow_distance
        radial = np.array([math.cos(angle), math.sin(angle)])
        tangent = np.array([-radial[1], radial[0]])
        home_d = ctx.home_ned[2]
        track_alt = int(s.follow_alt_mode) == TRACK_TARGET_ALT
        point = np.empty(3)
        point[0:2] = p[0:2] + dist * radial
        point[2] = (p[2] if track_alt else home_d) - s.follow_height
        vel = np.zeros(3)
        vel[0:2] = v[0:2] + dist * rate * tangent
        vel[2] = v[2] if track_alt else 0.0
        acc = np.zeros(3)
        acc[0:2] = -dist * rate * rate * radial + dist * self._alpha * tangent
        self.point = point
        pos_now = np.asarray(x[POS], dtype=float)
        kind = POSITION
        if home_d - pos_now[2] < SAFETY_ALTITUDE:  # emergency ascent: climb slowly, no horizontal motion
            kind, target, vel, acc = VELOCITY, np.array([0.0, 0.0, -EMERGENCY_ASCENT]), None, None
            self._climb_ne = None
        elif abs(point[2] - pos_now[2]) >= ALT_ACCEPTANCE:  # the height first, held where that began
            if self._climb_ne is None:
                self._climb_ne = np.array(self.shaper.z[0, 0:2])
            target = np.array([self._climb_ne[0], self._climb_ne[1], point[2]])
            vel, acc = np.zeros(3), np.zeros(3)
        else:
            self._climb_ne = None
            target = point
        d = p[0:2] - pos_now[0:2]
        r2 = float(d @ d)
        yaw_rate = 0.0
        if r2 > MIN_YAW_DISTANCE ** 2:
            self._yaw = math.atan2(d[1], d[0])
            dd = v[0:2] - np.asarray(x[VEL], dtype=float)[0:2]
            yaw_rate = float(d[0] * dd[1] - d[1] * dd[0]) / r2
        self.shaper.set_target(kind, target, vel, acc, yaw=self._yaw, yaw_rate=yaw_rate)
