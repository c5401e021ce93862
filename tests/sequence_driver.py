"""Flies a command sequence on a stepped :class:`sitl.api.Vehicle` and checks its invariants as it goes.

Not a test module (``tests/command_sequences.py`` generates the sequences,
``tests/test_command_sequences.py`` runs them). A :class:`SequenceDriver` owns one
vehicle (a fresh stack: the start is not the dominant cost, see
``docs/testing-sequences.md``), runs each :class:`~sequence_steps.Step`'s
pymavlink lines (:func:`sequence_steps.code`) on its ground station, then
waits the step's simulated time in slices of at most 1 s, and checks after
every command and every slice:

- **altitude**: the true altitude is at most :data:`MARGIN_V_M` above the
  highest altitude commanded so far (takeoff, go-to, change of altitude,
  orbit, mission items, offboard setpoints, sticks climbing, the return
  altitude ``RTL_RETURN_ALT`` once a return is asked for or a mission that
  returns is held); only accepted commands count, a refused one must not
  move the vehicle;
- **distance**: the true horizontal distance from home is at most
  :data:`MARGIN_H_M` beyond the farthest point commanded (go-to targets,
  orbit circles, mission items, offboard setpoints and what a velocity or a
  stick stream can reach in its time);
- **estimate** (EKF configurations): the estimate is within
  :data:`ESTIMATE_H_M` / :data:`ESTIMATE_V_M` of the truth at the estimate's
  own time (sensors are healthy throughout), a fixed conservative bound:
  eight times the largest error of benign flights in moderate wind
  (0.11 m horizontally, 0.38 m vertically, measured with
  ``Vehicle(estimator="ekf", sensors=True, wind="moderate")``);
- **mode**: the HEARTBEAT's PX4 mode and armed flag (asked for with
  REQUEST_MESSAGE) are the controller's status, allowing for the modes it
  went through since the last check (the adapter hears a status a few
  control periods late, and nothing while the clock stands);
- **ground**: the vehicle does not come down to the ground in a mode that
  holds or climbs (HOLD, ORBIT, TAKEOFF: in it at the check before and on the
  ground at this one), and is not left armed on the ground longer than PX4's
  land detector allows (``LNDMC_TRIG_TIME`` + ``COM_DISARM_LAND`` after a
  flight, ``COM_DISARM_PRFLT`` without one, :data:`GROUND_GRACE_S` more);
- **acks**: each command sent gets exactly one final COMMAND_ACK (a SET_MODE
  message too: PX4 acks it as DO_SET_MODE), and none comes unasked;
- **processes**: the simulator, controller and adapter are alive.

:meth:`SequenceDriver.finish` ends every sequence with LAND: within a simulated time
bounded by the altitude and ``MPC_LAND_SPEED`` the vehicle is on the ground
and disarmed; the full-rate record then shows no touchdown faster than
:data:`TOUCHDOWN_FACTOR` x ``MPC_LAND_SPEED`` while armed (a forced disarm
in the air falls, as asked). A violation raises one :class:`InvariantViolation`
subclass per failure class, so Hypothesis shrinks each class on its own.

:func:`sequence_scripts.script` prints a sequence as a standalone pymavlink test.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as M

from controller.autopilot.settings import FlightSettings
from controller.model.enums import Mode
from link import modes
from link.mission.item import Item
from sequence_steps import OFFBOARD_HZ, STICKS_HZ, S, Step, code
from sitl.api import Vehicle, VehicleError

__all__ = ["Config", "CONFIGS", "SequenceDriver", "InvariantViolation", "AltitudeAboveCommanded", "FartherThanCommanded",
           "EstimateOffTruth", "ModeMismatch", "GroundedInFlight", "ArmedOnGround", "HardTouchdown", "AckCount", "ProcessDied",
           "LandDidNotFinish", "replay", "ACK_S", "SETTLE_S", "MARGIN_H_M", "MARGIN_V_M", "ESTIMATE_H_M",
           "ESTIMATE_V_M", "TOUCHDOWN_FACTOR"]

NAN = math.nan
ACK_S = 10.0  # s of wall time a command waits for its COMMAND_ACK (sent once: a second ack would be a duplicate)
SLICE_S = 1.0  # s simulated: the longest run between two checks
SETTLE_S = 0.03  # s wall after an unacknowledged stream message, before the clock moves
MARGIN_H_M = 5.0  # m beyond the farthest point commanded (braking, the join of an orbit, wind)
MARGIN_V_M = 3.0  # m above the highest altitude commanded (a climb's overshoot, wind)
ESTIMATE_H_M = 3.0  # m, estimate to truth, horizontal (module docstring)
ESTIMATE_V_M = 3.0  # m, vertical
ESTIMATE_MAX_AGE_S = 0.5  # s simulated: an older estimate is not compared (the truth is extrapolated that far)
TOUCHDOWN_FACTOR = 3.0  # x MPC_LAND_SPEED: the fastest touchdown allowed
CONTACT_M = 0.05  # m above home: in contact with the (flat) ground
AIRBORNE_M = 1.0  # m above home: the vehicle has flown
LAND_EXTRA_S = 45.0  # s simulated beyond altitude / MPC_LAND_SPEED for LAND to end disarmed (brake, disarm delays)
GROUND_GRACE_S = 2.0  # s beyond PX4's land detector and auto-disarm times before an armed vehicle on the ground fails
HOLDING = (Mode.HOLD, Mode.ORBIT, Mode.TAKEOFF)  # modes that hold or climb: not ones to come down to the ground in
SETTINGS = FlightSettings()  # the vehicle's defaults (one source: the controller's own table)


@dataclass(frozen=True)
class Config:
    """One vehicle configuration: what the controller flies on, and the wind."""

    name: str
    estimator: str = "truth"
    sensors: bool = False
    wind: str = "none"

    def vehicle(self) -> Vehicle:
        return Vehicle(estimator=self.estimator, sensors=self.sensors, wind=self.wind)

    @property
    def ekf(self) -> bool:
        return self.estimator == "ekf"

    def kwargs_code(self) -> str:
        parts = [f"estimator={self.estimator!r}"] + (["sensors=True"] if self.sensors else [])
        return ", ".join(parts + ([f"wind={self.wind!r}"] if self.wind != "none" else []))


CONFIGS = {c.name: c for c in (
    Config("truth"), Config("truth-wind", wind="moderate"),
    Config("ekf", "ekf", True), Config("ekf-wind", "ekf", True, "moderate"),
)}


# ---------------------------------------------------------------------------- failure classes
class InvariantViolation(AssertionError):
    """A property of the vehicle that a command sequence broke; ``what`` names the class."""

    what = "invariant"


class AltitudeAboveCommanded(InvariantViolation):
    what = "altitude above the highest commanded"


class FartherThanCommanded(InvariantViolation):
    what = "farther from home than the farthest point commanded"


class EstimateOffTruth(InvariantViolation):
    what = "estimate off the truth with healthy sensors"


class ModeMismatch(InvariantViolation):
    what = "HEARTBEAT mode is not the mode flown"


class GroundedInFlight(InvariantViolation):
    what = "came down to the ground in a mode that holds or climbs"


class ArmedOnGround(InvariantViolation):
    what = "armed on the ground longer than the land detector allows"


class HardTouchdown(InvariantViolation):
    what = "touchdown faster than a landing"


class AckCount(InvariantViolation):
    what = "a command without exactly one COMMAND_ACK"


class ProcessDied(InvariantViolation):
    what = "a process of the vehicle died"


class LandDidNotFinish(InvariantViolation):
    what = "LAND did not bring the vehicle down disarmed in time"


# ---------------------------------------------------------------------------- what was commanded
@dataclass
class Envelope:
    """The highest altitude (m above home) and the farthest horizontal distance (m) commanded so far."""

    ceiling: float = 0.0
    reach: float = 0.0
    settings: dict = field(default_factory=lambda: {
        "MIS_TAKEOFF_ALT": SETTINGS.takeoff_alt, "RTL_RETURN_ALT": SETTINGS.rtl_return_alt,
        "MPC_XY_CRUISE": SETTINGS.cruise_speed})
    returns_held: bool = False  # a mission with a return item is held: RTL_RETURN_ALT counts
    orbit: tuple | None = None  # (centre_ne, |radius|, up) of the last accepted orbit

    def point(self, north: float, east: float, up: float = NAN) -> None:
        if math.isfinite(north) and math.isfinite(east):
            self.reach = max(self.reach, math.hypot(north, east))
        self.up(up)

    def up(self, up: float) -> None:
        if math.isfinite(up):
            self.ceiling = max(self.ceiling, up)


def _accepted(ack) -> bool:
    if ack is None:
        return False
    if ack.get_type() == "MISSION_ACK":
        return ack.type == M.MAV_MISSION_ACCEPTED
    return ack.result == M.MAV_RESULT_ACCEPTED


def _speed(x) -> float:
    return float(np.linalg.norm(np.asarray(x, dtype=float)))


def _dead(v: float, dz: float = SETTINGS.stick_deadzone) -> float:
    return 0.0 if abs(v) <= dz else (abs(v) - dz) / (1.0 - dz)


# ---------------------------------------------------------------------------- the driver
class SequenceDriver:
    """One vehicle flying one command sequence under the invariants (module docstring)."""

    def __init__(self, config: Config, vehicle: Vehicle | None = None, *, keep_going: bool = False) -> None:
        self.config = config
        self.keep_going = keep_going  # note every class's first violation and fly on (diagnosis), else raise
        self.violations: list[InvariantViolation] = []
        self.v = vehicle if vehicle is not None else config.vehicle()
        self.g = self.v.gcs
        self.env = Envelope()
        self.steps: list[Step] = []
        self.log: list[list] = []  # [step, ceiling, reach]: each step with the envelope in force once it is sent
        self.failure: InvariantViolation | None = None
        self.finished = False
        self.landing = False  # the teardown's LAND was sent
        self.margin_h = MARGIN_H_M + (ESTIMATE_H_M if config.ekf else 0.0)  # the vehicle flies the estimate
        self.margin_v = MARGIN_V_M + (ESTIMATE_V_M if config.ekf else 0.0)
        self.checks = 0
        self._sent: dict[int, int] = {}  # command -> sent (COMMAND_LONG, COMMAND_INT; SET_MODE as DO_SET_MODE)
        self._acked: dict[int, int] = {}  # command -> final COMMAND_ACKs heard
        self._aloft = False  # flown since it was last armed on the ground
        self._up_before = False  # off the ground at the last check
        self._armed_on_ground_t: float | None = None  # since when armed on the ground (s simulated)
        self._last_mode: Mode | None = None
        self._last_armed: bool | None = None
        self._events_read = 0
        self._hook_acks()
        self.ns = {"g": self.g, "v": self.v, "M": M, "nan": NAN, "HOME_AMSL": self.v.home.alt, "ACK_S": ACK_S,
                   "Item": Item, "run": self._run, "settle": lambda: time.sleep(SETTLE_S)}

    # ------------------------------------------------------------ acks
    def _hook_acks(self) -> None:
        mav = self.g.conn.mav
        prev, prev_args, prev_kw = mav.send_callback, mav.send_callback_args, mav.send_callback_kwargs

        def sent(msg, *args, **kwargs):
            t = msg.get_type()
            if t in ("COMMAND_LONG", "COMMAND_INT"):
                self._sent[msg.command] = self._sent.get(msg.command, 0) + 1
            elif t == "SET_MODE":
                self._sent[M.MAV_CMD_DO_SET_MODE] = self._sent.get(M.MAV_CMD_DO_SET_MODE, 0) + 1
            if prev is not None:
                prev(msg, *prev_args, **prev_kw)

        mav.set_send_callback(sent)

        def heard(conn, msg) -> None:
            if (msg.get_type() == "COMMAND_ACK" and msg.get_srcSystem() == self.g.target_system
                    and msg.result != M.MAV_RESULT_IN_PROGRESS):
                self._acked[msg.command] = self._acked.get(msg.command, 0) + 1

        self.g.conn.message_hooks.append(heard)

    def _check_acks(self, final: bool = False) -> None:
        for cmd in set(self._sent) | set(self._acked):
            sent, acked = self._sent.get(cmd, 0), self._acked.get(cmd, 0)
            if acked > sent or (final and acked != sent):
                name = M.enums["MAV_CMD"][cmd].name if cmd in M.enums["MAV_CMD"] else str(cmd)
                self._fail(AckCount, f"{name}: {sent} sent, {acked} COMMAND_ACKs heard")

    # ------------------------------------------------------------ running a step
    def apply(self, step: Step) -> None:
        """Send ``step``, check, then wait its time in checked slices."""
        self.steps.append(step)
        entry = [step, self.env.ceiling, self.env.reach]  # the envelope in force once the step is sent
        self.log.append(entry)
        st, status = self.v.state, self.v.status
        stream = step.kind in ("offboard", "sticks")
        if stream:
            self._extend(step, st, status)  # a stream is commanded as it is sent, whatever the mode
            entry[1:] = [self.env.ceiling, self.env.reach]
        for k in ("ack", "pv", "cur"):
            self.ns.pop(k, None)
        exec("\n".join(code(step)), self.ns)  # noqa: S102 - the step's own pymavlink lines (sequence_steps)
        ack = self.ns.get("ack")
        if step.kind == "param":
            pv = self.ns.get("pv")
            if pv is not None and abs(pv.param_value - step.a["value"]) < 1e-3:
                self.env.settings[step.a["name"]] = float(pv.param_value)
                if step.a["name"] == "RTL_RETURN_ALT" and self.env.returns_held:
                    self.env.up(pv.param_value)
        elif step.kind == "set_current":
            if step.a["form"] == "command" and ack is None:
                self._fail(AckCount, "DO_SET_MISSION_CURRENT: no COMMAND_ACK")
        elif ack is None:
            self._fail(AckCount, f"{step.kind}: no {'MISSION_ACK' if step.kind == 'upload' else 'COMMAND_ACK'} "
                                 f"within {ACK_S:g} s")
        elif not stream and _accepted(ack):
            self._extend(step, st, status)
        entry[1:] = [self.env.ceiling, self.env.reach]
        self.check(moved=stream)
        self._run(self.v, step.wait_s)

    def _extend(self, step: Step, st, status) -> None:
        """What an accepted ``step`` commands, into the envelope (``st``, ``status``: where the vehicle was)."""
        a, env, kind = step.a, self.env, step.kind
        pos_h = math.hypot(*st.pos_ned[:2])
        if kind == "takeoff":
            env.up(env.settings["MIS_TAKEOFF_ALT"] if math.isnan(a["alt"]) else a["alt"])
        elif kind == "set_mode" and (a["main"], a["sub"]) == (modes.MAIN_AUTO, modes.SUB_TAKEOFF):
            env.up(env.settings["MIS_TAKEOFF_ALT"])
        elif kind == "rtl" or (kind == "set_mode" and (a["main"], a["sub"]) == (modes.MAIN_AUTO, modes.SUB_RTL)):
            env.up(env.settings["RTL_RETURN_ALT"])
        elif kind == "goto":
            env.point(a["n"], a["e"], a["up"])
        elif kind == "change_alt":
            env.up(a["up"])
        elif kind == "orbit":
            orbiting = status.mode == Mode.ORBIT and env.orbit is not None
            prev = env.orbit if orbiting else None
            centre = (a["n"], a["e"]) if not math.isnan(a["n"]) else (prev[0] if prev else tuple(st.pos_ned[:2]))
            if math.isfinite(a["radius"]):
                radius = abs(a["radius"])
            else:
                radius = prev[1] if prev else math.hypot(st.pos_ned[0] - centre[0], st.pos_ned[1] - centre[1])
            up = a["up"] if math.isfinite(a["up"]) else (prev[2] if prev else st.altitude_m)
            env.orbit = (centre, radius, up)
            env.reach = max(env.reach, math.hypot(*centre) + radius)
            env.up(up)
        elif kind == "upload":
            for item_kind, n, e, up, p1, p2 in a["items"]:
                if item_kind == "RETURN_TO_LAUNCH":
                    env.returns_held = True
                    env.up(env.settings["RTL_RETURN_ALT"])
                elif item_kind == "LOITER_TURNS":
                    env.reach = max(env.reach, math.hypot(n, e) + abs(p2))
                    env.up(up)
                elif item_kind in ("WAYPOINT", "TAKEOFF", "LOITER_TIME"):
                    env.point(n, e, up)
                elif item_kind == "LAND":
                    env.point(n, e)
            if not any(it[0] == "RETURN_TO_LAUNCH" for it in a["items"]):
                env.returns_held = False
        elif kind == "offboard":
            t_cmd = max(2, round(a["duration"] * OFFBOARD_HZ)) / OFFBOARD_HZ + SETTINGS.offboard_loss_s
            if a["setpoint"] == "position":
                env.point(a["n"], a["e"], a["up"])
            else:  # a velocity for the stream's time and the loss time, then a brake (and the speed it had)
                v_h = min(math.hypot(a["vn"], a["ve"]), SETTINGS.max_speed)
                env.reach = max(env.reach, pos_h + v_h * t_cmd + self._brake(v_h) + self._brake(_speed(st.vel_ned)))
                env.up(st.altitude_m + max(-a["vd"], 0.0) * t_cmd)
        elif kind == "sticks":
            t_cmd = max(2, round(a["duration"] * STICKS_HZ)) / STICKS_HZ + SETTINGS.manual_loss_s
            s_h = math.hypot(_dead(a["x"] / 1000.0), _dead(a["y"] / 1000.0))
            if a["main"] == modes.MAIN_ALTCTL:  # acceleration sticks: MPC_ACC_HOR x stick up to the speed cap
                acc, cap = SETTINGS.acc_max * s_h, max(SETTINGS.manual_speed, SETTINGS.manual_up)
                t_cap = cap / acc if acc > 0 else math.inf
                v_h = min(cap, acc * t_cmd)
                far = 0.5 * acc * t_cmd ** 2 if t_cmd <= t_cap else 0.5 * cap * t_cap + cap * (t_cmd - t_cap)
            else:  # velocity sticks: MPC_VEL_MANUAL x stick
                v_h = SETTINGS.manual_speed * s_h
                far = v_h * t_cmd
            env.reach = max(env.reach, pos_h + far + self._brake(v_h) + self._brake(_speed(st.vel_ned)))
            climb = SETTINGS.manual_up * _dead((a["z"] - 500.0) / 500.0) if a["z"] > 500 else 0.0
            env.up(st.altitude_m + climb * t_cmd)

    @staticmethod
    def _brake(speed: float) -> float:
        """m to stop from ``speed``: HOLD's smooth brake, allowed twice the distance of a constant MPC_ACC_HOR."""
        return speed * speed / SETTINGS.acc_max

    def _run(self, v, seconds: float) -> None:
        """Advance the clock ``seconds`` in slices of at most :data:`SLICE_S`, checking after each."""
        left = float(seconds)
        while left > 1e-9:
            dt = min(SLICE_S, left)
            try:
                v.run_for(dt)
            except VehicleError as exc:
                self._fail(ProcessDied, str(exc), fatal=True)
            left -= dt
            self.check(moved=True)

    # ------------------------------------------------------------ the invariants
    def _fail(self, cls: type[InvariantViolation], text: str, fatal: bool = False) -> None:
        t = self.v.state.t
        exc = cls(f"{cls.what} at t={t:.2f} s after {len(self.steps)} step(s): {text}")
        exc.t = t
        if self.failure is None:
            self.failure = exc
        if self.keep_going and not fatal:
            if not any(type(e) is cls for e in self.violations):
                self.violations.append(exc)
            return
        raise exc

    def check(self, moved: bool = True) -> None:
        """Every invariant (the mode and the ground only when the clock moved since the last command)."""
        self.checks += 1
        try:
            self.v.check_alive()
        except VehicleError as exc:
            self._fail(ProcessDied, str(exc), fatal=True)
        st = self.v.state
        env = self.env
        alt, dist = st.altitude_m, math.hypot(*st.pos_ned[:2])
        if alt > env.ceiling + self.margin_v:
            self._fail(AltitudeAboveCommanded, f"{alt:.1f} m above home, the highest commanded {env.ceiling:.1f} m")
        if dist > env.reach + self.margin_h:
            self._fail(FartherThanCommanded, f"{dist:.1f} m from home, the farthest commanded {env.reach:.1f} m")
        self._check_estimate(st)
        self._check_acks()
        if moved:
            status = self.v.status
            before = self._last_mode
            self._check_mode(status)
            self._check_ground(st, status, before)

    def _check_estimate(self, st) -> None:
        e = self.v.estimate
        if not self.config.ekf or e is None or not 0.0 <= st.t - e.t <= ESTIMATE_MAX_AGE_S:
            return
        truth = st.pos_ned - st.vel_ned * (st.t - e.t)  # the truth at the estimate's time
        err = np.asarray(e.x[0:3]) - truth
        h, vert = math.hypot(err[0], err[1]), abs(err[2])
        if h > ESTIMATE_H_M or vert > ESTIMATE_V_M:
            self._fail(EstimateOffTruth, f"estimate {h:.1f} m off horizontally, {vert:.1f} m vertically "
                                         f"(bound {ESTIMATE_H_M:g} / {ESTIMATE_V_M:g} m) at t={e.t:.2f} s")

    def _modes_since(self) -> set[Mode]:
        """The modes the controller's events say it entered since the last look."""
        seen = set()
        events = self.v.events
        for ev in events[self._events_read:]:
            if ev.source == "controller" and ev.text.startswith("mode "):
                name = ev.text[5:].split(":")[0].split()[0]
                if name in Mode.__members__:
                    seen.add(Mode[name])
        self._events_read = len(events)
        return seen

    def _check_mode(self, status) -> None:
        ack = self.g.command_long(M.MAV_CMD_REQUEST_MESSAGE, float(M.MAVLINK_MSG_ID_HEARTBEAT), tries=1,
                                  timeout=ACK_S)
        if ack is None:
            return self._fail(AckCount, "REQUEST_MESSAGE (HEARTBEAT): no COMMAND_ACK")
        hb = self.g.wait("HEARTBEAT", 3.0, lambda h: h.get_srcComponent() == self.g.target_component)
        if hb is None:
            return self._fail(ModeMismatch, "no HEARTBEAT after REQUEST_MESSAGE")
        shown = modes.unpack(hb.custom_mode)
        armed = bool(hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        recent = self._modes_since() | {status.mode} | ({self._last_mode} if self._last_mode is not None else set())
        allowed = {modes.PX4_MODE[m] for m in recent}
        armed_ok = armed == status.armed or (self._last_armed is not None and armed == self._last_armed)
        if shown not in allowed or not armed_ok:
            names = "/".join(sorted(m.name for m in recent))
            self._fail(ModeMismatch, f"HEARTBEAT says {modes.NAMES.get(shown, shown)}"
                                     f"{' armed' if armed else ' disarmed'}, the controller flies "
                                     f"{status.mode.name}{' armed' if status.armed else ' disarmed'} ({names} of late)")
        self._last_mode, self._last_armed = status.mode, status.armed

    def _check_ground(self, st, status, before: Mode | None) -> None:
        """Not brought down in a mode that holds or climbs; not left armed on the ground past the land detector.

        ``before``: the controller's mode at the previous check.
        """
        armed_idle = status.armed and st.on_ground
        if st.altitude_m > AIRBORNE_M:
            self._aloft = True
        if not st.on_ground:
            self._up_before = True
            self._armed_on_ground_t = None
            return
        if self._up_before and self._aloft and status.armed and status.mode in HOLDING and before in HOLDING:
            self._fail(GroundedInFlight, f"came down to the ground in {status.mode.name}, armed, at "
                                         f"({st.pos_ned[0]:.1f}, {st.pos_ned[1]:.1f}) m")
        self._up_before = False
        if not armed_idle:
            self._armed_on_ground_t = None
            self._aloft = False
            return
        if self._armed_on_ground_t is None:
            self._armed_on_ground_t = st.t
        # PX4's land detector: landed LNDMC_TRIG_TIME after the touchdown, disarmed COM_DISARM_LAND later;
        # armed without taking off, disarmed after COM_DISARM_PRFLT
        limit = (SETTINGS.touchdown_s + SETTINGS.disarm_delay if self._aloft else SETTINGS.disarm_preflight) \
            + GROUND_GRACE_S
        if st.t - self._armed_on_ground_t > limit:
            self._fail(ArmedOnGround, f"armed on the ground in {status.mode.name} for "
                                      f"{st.t - self._armed_on_ground_t:.0f} s ({'after a flight' if self._aloft else 'never flown'}"
                                      f": PX4 disarms within {limit - GROUND_GRACE_S:g} s)")
            self._armed_on_ground_t = None

    # ------------------------------------------------------------ the end
    def finish(self) -> None:
        """LAND; on the ground and disarmed in bounded time; no hard touchdown in the record; every ack."""
        land = S("land")
        self.landing = True
        self.ns.pop("ack", None)
        exec("\n".join(code(land)), self.ns)  # noqa: S102
        if self.ns.get("ack") is None:
            self._fail(AckCount, "LAND: no COMMAND_ACK")
        st = self.v.state
        if st.on_ground:  # PX4 disarms a vehicle that did not take off COM_DISARM_PRFLT after arming
            limit = SETTINGS.disarm_preflight + SETTINGS.touchdown_s + SETTINGS.disarm_delay + GROUND_GRACE_S
        else:
            limit = LAND_EXTRA_S + max(st.altitude_m, 0.0) / SETTINGS.land_speed
        t_end = st.t + limit
        while True:
            st = self.v.state
            if st.on_ground and not self.v.status.armed:
                break
            if st.t >= t_end - 1e-9:
                s = self.v.status
                self._fail(LandDidNotFinish, f"{limit:.0f} s after LAND: {st.altitude_m:.1f} m up, "
                                             f"{s.mode.name}, {'armed' if s.armed else 'disarmed'}")
                break
            self._run(self.v, SLICE_S)
        self._check_touchdowns()
        self.g.collect(0.2)
        self._check_acks(final=True)
        self.finished = True

    def _check_touchdowns(self) -> None:
        if self.v.state.seq == 0:
            return  # the clock never ran: nothing recorded
        rec = self.v.record()
        alt, vd, t = -rec["pos_d"], rec["vel_d"], rec["t"]
        armed, mode = rec["armed"], rec["mode"]
        limit = TOUCHDOWN_FACTOR * SETTINGS.land_speed
        contact = np.flatnonzero((alt[1:] <= CONTACT_M) & (alt[:-1] > CONTACT_M)) + 1
        for k in contact:
            speed = float(np.max(vd[max(0, k - 25):k]))  # the last 50 ms before the contact
            if speed > limit and armed[k]:
                self._fail(HardTouchdown, f"touchdown at {speed:.2f} m/s (at most {limit:.2f} m/s, "
                                          f"{TOUCHDOWN_FACTOR:g} x MPC_LAND_SPEED) at t={t[k]:.2f} s in "
                                          f"{Mode(int(mode[k])).name}")

    def close(self) -> None:
        self.v.close()


def replay(config: Config | str, steps, *, keep_going: bool = False) -> SequenceDriver:
    """Fly ``steps`` on a fresh vehicle of ``config`` under the invariants, LAND at the end; the driver.

    Raises the first violation; with ``keep_going`` the whole sequence is
    flown, the first violation of each class noted in ``SequenceDriver.violations``,
    and nothing raised.
    """
    cfg = CONFIGS[config] if isinstance(config, str) else config
    d = SequenceDriver(cfg, keep_going=keep_going)
    try:
        for step in steps:
            d.apply(step)
        d.finish()
    finally:
        d.close()
    return d
