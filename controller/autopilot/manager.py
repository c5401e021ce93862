"""The vehicle's modes around a controller: arming, takeoff, missions, hold, landing, tracking.

:class:`Autopilot` sits between the lockstep and a :class:`controller.laws.base.Controller`.
Every control period the controller process calls :meth:`Autopilot.step` with
the plant state; commands, missions and parameters arrive from the MAVLink
adapter (zenoh queries, other threads) through ``handle_*``. All timed
behaviour (item times, touchdown confirmation, auto-disarm) runs on the
simulated ``t`` given to ``step``, never on wall time, so it does not change
with the simulator's ``--speed``.

Modes (:class:`controller.model.enums.Mode`):

- DISARMED: output ``(0, 0)``. ARMED: on the ground, idle, output ``(0, 0)``.
- TAKEOFF: vertical climb to the commanded altitude; then HOLD.
- MISSION: the :class:`~controller.autopilot.mission.FlightPlan` of the mission; a mission
  that ends without LAND ends in HOLD, one with LAND ends at touchdown in ARMED.
- HOLD: stop smoothly (C^4 brake from the reference in force) and hover there.
- LAND: stop smoothly, descend at the land speed; touchdown (``on_ground`` for
  ``AP_TD_CONFIRM`` s) ends it in ARMED; disarms ``AP_DISARM_S`` s later.
- TRACK: ``step`` is exactly ``controller.update(t, x, trajectory.sample(t))``.

Choices:

- The controller's observers are reset from the state at the first state
  received, when leaving the ground (takeoff, mission start) and when armed in
  the air. The controller is not updated while DISARMED/ARMED.
- A controller process that starts while the vehicle is in the air (a
  restart mid-flight) comes up in HOLD where the vehicle is, braking from the
  measured velocity, unless it was told to :meth:`track`.
- A mission upload replaces the held mission whole or not at all. Replaced
  while flying it (MISSION), the vehicle switches to HOLD (stopping smoothly)
  and waits for a new MISSION_START: a new mission is never flown unasked.
- Mission item numbers in commands and status are indices into
  ``MissionRequest.items`` (as :mod:`controller.transport.wire` documents; the adapter maps
  them to MAVLink seqs): MISSION_START ``p1 >= 0`` starts at item ``p1``,
  ``p1 < 0`` at the current item; SET_MISSION_CURRENT ``p1`` makes item ``p1``
  current (while flying the mission it re-plans from there at once). Event
  texts name MAVLink seqs (what a person reads); items sharing a seq (a
  waypoint and its hold, split by the adapter) give one "reached" event.
- Non-finite state: nothing is computed, the last output is held and an ERROR
  event is emitted (once until the state is finite again).
- Thread safety: one re-entrant lock held for each ``step`` and each
  ``handle_*`` (planning a mission takes milliseconds; the lockstep waits).

Event texts (``EventMsg.text``, source ``"controller"``) start with fixed
words a ground link may parse: ``"mode <NAME>"``, ``"armed"``, ``"disarmed"``,
``"reached item <seq>"``, ``"mission <id> accepted"``, ``"mission cleared"``,
``"mission finished"``, ``"takeoff complete"``, ``"touchdown"``.
"""

from __future__ import annotations

import math
import threading

import numpy as np

from controller.laws.base import Controller
from controller.params import param_table, with_param
from controller.autopilot.mission.capability import CAPABILITY, Capability
from controller.autopilot.mission.plan import FlightPlan, plan_hold, plan_land, plan_mission, plan_takeoff
from controller.autopilot.mission.validate import Mission, MissionError, validate
from controller.autopilot.settings import FlightSettings
from controller.math.mrp import to_euler
from controller.trajectory.base import Trajectory
from controller.math.vec3 import all_finite as _all_finite
from controller.model.vehicle import VehicleModel
from controller.model.state import REFERENCE_SIZE
from controller.model.enums import Command, Mode, Result, Severity
from controller.transport.wire import (
    CommandRequest,
    EventMsg,
    MissionRequest,
    ParamOp,
    ParamReply,
    ParamRequest,
    Reply,
    StatusMsg,
)

FLYING = frozenset({Mode.TAKEOFF, Mode.MISSION, Mode.HOLD, Mode.LAND})
_TRACK, _ARMED = Mode.TRACK, Mode.ARMED  # module constants: an Enum class attribute lookup costs ~0.2 us
_ZERO3 = np.zeros(3)


class Autopilot:
    """Modes, reference and mission around a controller.

    Parameters
    ----------
    controller : Controller
        The control law (its ``params()``/``set_param()`` are served too).
    nominal : VehicleModel
        The controller's nominal model (kept for the node; the autopilot idles at 0 N).
    settings : FlightSettings
        Initial vehicle settings (parameters ``AP_*``).
    capability : Capability
        What the vehicle flies: item kinds and the limits of an uploaded mission.
    resume_in_air : bool
        On a first state in the air, come up in HOLD (True) or stay DISARMED.
    source : str
        ``EventMsg.source`` of the events.
    max_events : int
        The oldest undrained events are dropped beyond this many.
    """

    thread_safe = True  # every entry point holds the re-entrant lock (module docstring)

    def __init__(
        self,
        controller: Controller,
        nominal: VehicleModel,
        *,
        settings: FlightSettings = FlightSettings(),
        capability: Capability = CAPABILITY,
        resume_in_air: bool = True,
        source: str = "controller",
        max_events: int = 256,
    ) -> None:
        self.controller = controller
        self.nominal = nominal
        self.settings = settings
        self.capability = capability
        self.limits = capability.limits
        self.resume_in_air = resume_in_air
        self.source = source
        self.max_events = max_events
        self.events: list[EventMsg] = []
        self._lock = threading.RLock()
        self._mode = Mode.DISARMED
        self._plan: FlightPlan | None = None
        self._plan_ended = False
        self._track: Trajectory | None = None
        self._mission: Mission | None = None
        self._mission_id = 0
        self._current_index = -1
        self._reached_index = -1
        self._next_reached = 0
        self._next_done = 0
        self._x: np.ndarray | None = None
        self._t = 0.0
        self._on_ground = True
        self._ref: np.ndarray | None = None
        self._thrust = 0.0
        self._torque = np.zeros(3)
        self._need_reset = False
        self._ground_since: float | None = None
        self._touchdown_t: float | None = None
        self._bad_state = False
        self._bad_output = False
        self._next: tuple = (None, math.nan, None)  # (trajectory, t, reference) sampled by prepare()

    # ------------------------------------------------------------------
    # Read-only views
    # ------------------------------------------------------------------
    @property
    def mode(self) -> Mode:
        return self._mode

    @property
    def armed(self) -> bool:
        return self._mode != Mode.DISARMED

    @property
    def mission(self) -> Mission | None:
        return self._mission

    @property
    def plan(self) -> FlightPlan | None:
        return self._plan

    @property
    def mission_current(self) -> int:
        return self._current_index

    @property
    def mission_reached(self) -> int:
        return self._reached_index

    def drain_events(self) -> list[EventMsg]:
        """The events since the last drain, oldest first."""
        with self._lock:
            out, self.events = self.events, []
            return out

    # ------------------------------------------------------------------
    # The control period
    # ------------------------------------------------------------------
    def reset(self, t: float, x: np.ndarray) -> None:
        """Re-initialise the controller's observers from ``x`` at ``t`` (modes and mission are kept)."""
        with self._lock:
            self.controller.reset(t, x)
            self._need_reset = False

    def track(self, trajectory: Trajectory) -> None:
        """Fly ``trajectory`` (sampled at the simulated time) in Mode.TRACK from the next step."""
        with self._lock:
            if self._x is not None and self._mode in (Mode.DISARMED, Mode.ARMED):
                self._need_reset = True  # the controller has not run: its observers are stale
            self._track = trajectory
            self._plan = None
            self._set_mode(Mode.TRACK)

    def step(self, seq: int, t: float, x: np.ndarray, on_ground: bool) -> tuple[float, np.ndarray]:
        """One control period: the command ``(thrust N, torque_body N m)`` for state ``x`` at ``t``."""
        with self._lock:
            x = np.array(x, dtype=np.float64)  # our own contiguous copy: the caller's array may change
            if not (math.isfinite(t) and _all_finite(x)):
                if not self._bad_state:
                    self._bad_state = True
                    self._event(Severity.ERROR, "non-finite state: holding the last command")
                return self._thrust, self._torque.copy()
            if self._bad_state:
                self._bad_state = False
                self._event(Severity.NOTICE, "state finite again")
            first = self._x is None
            self._x = x
            self._t = t = float(t)
            self._on_ground = on_ground = bool(on_ground)
            if first:
                self._first_state(t, x, on_ground)
            mode = self._mode
            if mode == _TRACK or mode in FLYING:
                if self._need_reset:
                    self.controller.reset(t, x)
                    self._need_reset = False
                traj = self._track if mode == _TRACK else self._plan.trajectory
                nxt_traj, nxt_t, nxt_ref = self._next
                ref = nxt_ref if nxt_traj is traj and nxt_t == t else traj.sample(t)
                thrust, torque = self.controller.update(t, x, ref)
                if mode != _TRACK:
                    self._progress(t, on_ground)
                    if self._mode not in FLYING:  # touchdown in this step
                        thrust, torque = 0.0, _ZERO3.copy()
            else:
                ref = None
                thrust, torque = 0.0, _ZERO3.copy()
                if mode == _ARMED:
                    self._auto_disarm(t)
            thrust = float(thrust)
            if not math.isfinite(thrust + sum(np.asarray(torque).tolist())):
                if not self._bad_output:
                    self._bad_output = True
                    self._event(Severity.ERROR, "non-finite command from the controller: holding the last one")
                return self._thrust, self._torque.copy()
            self._bad_output = False
            if ref is not None:
                self._ref = ref
            self._thrust, self._torque = thrust, torque
            return thrust, torque

    def prepare(self, t: float) -> None:
        """Sample the reference for a coming step at ``t`` now (between steps, off the critical path).

        :meth:`step` at exactly ``t`` with the same trajectory uses it; anything
        else (a mode change, another time) samples afresh: the command is the same.
        """
        with self._lock:
            mode = self._mode
            if mode == _TRACK:
                traj = self._track
            elif mode in FLYING and self._plan is not None:
                traj = self._plan.trajectory
            else:
                return
            self._next = (traj, t, traj.sample(t))

    def _first_state(self, t: float, x: np.ndarray, on_ground: bool) -> None:
        self.controller.reset(t, x)
        self._need_reset = False
        if self._mode == Mode.DISARMED and not on_ground and self.resume_in_air:
            self._start_plan(Mode.HOLD, plan_hold(t, self._state_ref(x, moving=True), self.settings), reset=False)
            self._event(Severity.WARNING, "controller started in flight: holding where the vehicle is")

    def _progress(self, t: float, on_ground: bool) -> None:
        plan = self._plan
        tl = plan.timeline
        while self._next_reached < len(tl) and tl[self._next_reached].t_reached <= t:
            self._reach(tl[self._next_reached].index)
            self._next_reached += 1
        while self._next_done < len(tl) and tl[self._next_done].t_done <= t:
            self._next_done += 1
        if self._next_done < len(tl):
            self._current_index = tl[self._next_done].index
        if not plan.lands:
            if not self._plan_ended and t >= plan.t_end:
                self._plan_ended = True
                if self._mode == Mode.TAKEOFF:
                    self._event(Severity.INFO, "takeoff complete")
                    self._set_mode(Mode.HOLD)
                elif self._mode == Mode.MISSION:
                    self._event(Severity.INFO, "mission finished")
                    self._set_mode(Mode.HOLD)
            return
        if t < plan.t_end or not on_ground:
            self._ground_since = None
            return
        if self._ground_since is None:
            self._ground_since = t
        if t - self._ground_since >= self.settings.touchdown_s - 1e-9:
            self._touchdown(t)

    def _touchdown(self, t: float) -> None:
        self._event(Severity.INFO, "touchdown")
        if self._mode == Mode.MISSION:
            tl = self._plan.timeline
            while self._next_reached < len(tl):
                self._reach(tl[self._next_reached].index)
                self._next_reached += 1
            self._event(Severity.INFO, "mission finished")
        self._plan = None
        self._touchdown_t = t
        self._set_mode(Mode.ARMED)

    def _auto_disarm(self, t: float) -> None:
        delay = self.settings.disarm_delay
        if self._touchdown_t is not None and delay > 0 and t - self._touchdown_t >= delay - 1e-9:
            self._touchdown_t = None
            self._set_mode(Mode.DISARMED)
            self._event(Severity.INFO, "disarmed after landing")

    def _reach(self, index: int) -> None:
        items = self._mission.items if self._mission is not None else ()
        seq = items[index].seq if 0 <= index < len(items) else index
        prev = self._reached_index
        self._reached_index = index
        if 0 <= prev < len(items) and items[prev].seq == seq:
            return  # two items from one MAVLink item (a waypoint and its hold): one event
        self._event(Severity.INFO, f"reached item {seq}")

    # ------------------------------------------------------------------
    # Helpers
    # ------------------------------------------------------------------
    def _event(self, severity: Severity, text: str) -> None:
        self.events.append(EventMsg(severity, self.source, text))
        excess = len(self.events) - self.max_events
        if excess > 0:
            del self.events[:excess]

    def _set_mode(self, mode: Mode, why: str = "") -> None:
        if mode != self._mode:
            self._mode = mode
            self._event(Severity.INFO, f"mode {mode.name}" + (f": {why}" if why else ""))

    def _in_air(self) -> bool:
        return self._x is not None and not self._on_ground

    def _state_ref(self, x: np.ndarray, moving: bool = False) -> np.ndarray:
        """A reference at the measured position and heading; with the measured velocity if ``moving``."""
        ref = np.zeros(REFERENCE_SIZE)
        ref[0:3] = x[0:3]
        if moving:
            ref[3:6] = x[3:6]
        ref[15] = float(to_euler(np.ascontiguousarray(x[6:9]))[2])
        return ref

    def _current_ref(self) -> np.ndarray:
        """The reference in force now (flying), or the measured state at rest (on the ground)."""
        if self._mode in FLYING or self._mode == Mode.TRACK:
            if self._ref is not None:
                return self._ref.copy()
            return self._state_ref(self._x, moving=True)
        return self._state_ref(self._x)

    def _start_plan(self, mode: Mode, plan: FlightPlan, reset: bool, why: str = "") -> None:
        self._plan = plan
        self._plan_ended = False
        self._track = None
        self._next_reached = 0
        self._next_done = 0
        self._ground_since = None
        self._touchdown_t = None
        if reset:
            self._need_reset = True
        if mode == Mode.MISSION and plan.timeline:
            self._current_index = plan.timeline[0].index
        self._set_mode(mode, why)

    # ------------------------------------------------------------------
    # Commands
    # ------------------------------------------------------------------
    def handle_command(self, req: CommandRequest) -> Reply:
        """Answer a vehicle command; the state changes take effect from the next step."""
        with self._lock:
            try:
                cmd = Command(req.command)
            except ValueError:
                return Reply(Result.UNSUPPORTED, f"unknown command {req.command!r}")
            try:
                return self._command(cmd, req)
            except MissionError as exc:
                return Reply(exc.result, exc.text)
            except (ValueError, ArithmeticError) as exc:
                self._event(Severity.ERROR, f"{cmd.name} failed: {exc}")
                return Reply(Result.FAILED, str(exc))

    def _command(self, cmd: Command, req: CommandRequest) -> Reply:
        mode = self._mode
        if cmd == Command.ARM:
            if mode != Mode.DISARMED:
                return Reply(Result.ACCEPTED, "already armed")
            if self._x is None and not req.force:
                return Reply(Result.DENIED, "no vehicle state yet")
            if self._in_air():
                if not req.force:
                    return Reply(Result.DENIED, "in the air: arming refused (force to override)")
                self._event(Severity.WARNING, "armed in the air (forced)")
                plan = plan_hold(self._t, self._state_ref(self._x, moving=True), self.settings)
                self._start_plan(Mode.HOLD, plan, reset=True)
                return Reply(Result.ACCEPTED, "armed in the air: holding")
            self._touchdown_t = None
            self._set_mode(Mode.ARMED)
            self._event(Severity.INFO, "armed")
            return Reply(Result.ACCEPTED)

        if cmd == Command.DISARM:
            if mode == Mode.DISARMED:
                return Reply(Result.ACCEPTED, "already disarmed")
            if self._in_air() and mode != Mode.ARMED and not req.force:
                return Reply(Result.DENIED, "in the air: disarming refused (force to override)")
            forced = self._in_air() and mode != Mode.ARMED
            self._plan = None
            self._track = None
            self._set_mode(Mode.DISARMED)
            if forced:
                self._event(Severity.WARNING, "disarmed in the air (forced)")
            else:
                self._event(Severity.INFO, "disarmed")
            return Reply(Result.ACCEPTED)

        if cmd == Command.TAKEOFF:
            alt = req.p1 if (math.isfinite(req.p1) and req.p1 > 0) else self.settings.takeoff_alt
            if alt > self.limits.max_altitude_m:
                return Reply(Result.INVALID, f"takeoff altitude {alt:g} m above {self.limits.max_altitude_m:g} m")
            if mode == Mode.DISARMED:
                return Reply(Result.DENIED, "not armed")
            if mode != Mode.ARMED or self._x is None:
                return Reply(Result.DENIED, "already flying")
            ref = self._state_ref(self._x)
            plan = plan_takeoff(self._t, ref[0:3], float(ref[15]), alt, self.settings)
            self._start_plan(Mode.TAKEOFF, plan, reset=True)
            return Reply(Result.ACCEPTED, f"taking off to {alt:g} m")

        if cmd == Command.LAND:
            if mode in (Mode.DISARMED, Mode.ARMED):
                return Reply(Result.DENIED, "not flying")
            if mode == Mode.LAND:
                return Reply(Result.ACCEPTED, "already landing")
            self._start_plan(Mode.LAND, plan_land(self._t, self._current_ref(), self.settings), reset=False)
            return Reply(Result.ACCEPTED)

        if cmd == Command.HOLD:
            if mode in (Mode.DISARMED, Mode.ARMED):
                return Reply(Result.DENIED, "not flying")
            if mode == Mode.HOLD:
                return Reply(Result.ACCEPTED, "already holding")
            self._start_plan(Mode.HOLD, plan_hold(self._t, self._current_ref(), self.settings), reset=False)
            return Reply(Result.ACCEPTED)

        if cmd in (Command.MISSION_START, Command.SET_MISSION_CURRENT):
            m = self._mission
            if m is None or not m.items:
                return Reply(Result.DENIED, "no mission")
            if req.p1 < 0 or not math.isfinite(req.p1):
                if cmd == Command.SET_MISSION_CURRENT:
                    return Reply(Result.INVALID, f"no item {req.p1:g}")
                idx = min(max(self._current_index, 0), len(m.items) - 1)
            else:
                idx = int(req.p1)
            if not 0 <= idx < len(m.items):
                return Reply(Result.INVALID, f"no item {req.p1:g} in a mission of {len(m.items)}")
            if cmd == Command.SET_MISSION_CURRENT and mode != Mode.MISSION:
                self._current_index = idx
                return Reply(Result.ACCEPTED, f"current item {idx} (seq {m.items[idx].seq})")
            if mode == Mode.DISARMED:
                return Reply(Result.DENIED, "not armed")
            on_ground = mode == Mode.ARMED
            if self._x is None:
                return Reply(Result.DENIED, "no vehicle state yet")
            plan = plan_mission(m, idx, self._t, self._current_ref(), on_ground, self.settings, self.limits)
            if cmd == Command.MISSION_START:
                self._reached_index = -1
            self._start_plan(Mode.MISSION, plan, reset=on_ground)
            return Reply(Result.ACCEPTED, f"mission from item {idx} (seq {m.items[idx].seq})")

        return Reply(Result.UNSUPPORTED, f"{cmd.name} not handled")

    # ------------------------------------------------------------------
    # Missions
    # ------------------------------------------------------------------
    def handle_mission(self, req: MissionRequest) -> Reply:
        """Replace the mission whole, or answer why not (the held mission is then untouched)."""
        with self._lock:
            pos = self._x[0:3] if self._x is not None else np.zeros(3)
            try:
                m = validate(req, pos, self.capability)
            except MissionError as exc:
                return Reply(exc.result, exc.text)
            except (TypeError, ValueError, AttributeError) as exc:
                return Reply(Result.INVALID, f"malformed mission: {exc}")
            flying_it = self._mode == Mode.MISSION
            self._mission_id = m.mission_id
            self._reached_index = -1
            if not m.items:
                self._mission = None
                self._current_index = -1
                self._event(Severity.INFO, "mission cleared")
            else:
                self._mission = m
                self._current_index = 0
                self._event(Severity.INFO, f"mission {m.mission_id} accepted: {len(m.items)} items")
            if flying_it:
                plan = plan_hold(self._t, self._current_ref(), self.settings)
                self._start_plan(Mode.HOLD, plan, reset=False, why="mission replaced")
            return Reply(Result.ACCEPTED, f"{len(m.items)} items")

    # ------------------------------------------------------------------
    # Parameters
    # ------------------------------------------------------------------
    def _settings_params(self) -> list[tuple[str, float]]:
        s = self.settings
        return [(p.name, float(getattr(s, p.field))) for p in param_table(FlightSettings)]

    def params(self) -> list[tuple[str, float]]:
        """The controller's parameters, then the vehicle settings ``AP_*``, in table order."""
        return list(self.controller.params()) + self._settings_params()

    def handle_param(self, req: ParamRequest) -> ParamReply:
        with self._lock:
            try:
                op = ParamOp(req.op)
            except ValueError:
                return ParamReply(Result.UNSUPPORTED, (), f"unknown op {req.op!r}")
            if op == ParamOp.LIST:
                return ParamReply(Result.ACCEPTED, tuple(self.params()))
            table = dict(self.params())
            if req.name not in table:
                return ParamReply(Result.UNKNOWN, (), f"no parameter {req.name!r}")
            if op == ParamOp.GET:
                return ParamReply(Result.ACCEPTED, ((req.name, table[req.name]),))
            value = float(req.value)
            try:
                if req.name in dict(self._settings_params()):
                    self.settings = with_param(self.settings, req.name, value)
                    now = float(dict(self._settings_params())[req.name])
                else:
                    now = float(self.controller.set_param(req.name, value))
            except KeyError:
                return ParamReply(Result.UNKNOWN, (), f"no parameter {req.name!r}")
            except (ValueError, TypeError) as exc:
                return ParamReply(Result.INVALID, ((req.name, table[req.name]),), str(exc))
            return ParamReply(Result.ACCEPTED, ((req.name, now),))

    # ------------------------------------------------------------------
    # Telemetry
    # ------------------------------------------------------------------
    def status(self, seq: int, t: float) -> StatusMsg:
        """What the autopilot is doing, for the ground (all fields finite)."""
        with self._lock:
            if self._ref is not None and self._mode not in (Mode.DISARMED, Mode.ARMED):
                ref = self._ref
            elif self._x is not None:
                ref = self._state_ref(self._x)
            else:
                ref = np.zeros(REFERENCE_SIZE)
            try:
                d = self.controller.diagnostics()
                da, dr = np.asarray(d.dist_accel_ned, float), np.asarray(d.dist_rot, float)
            except Exception:  # a controller that has not run yet
                da, dr = np.zeros(3), np.zeros(3)
            if not np.all(np.isfinite(da)):
                da = np.zeros(3)
            if not np.all(np.isfinite(dr)):
                dr = np.zeros(3)
            return StatusMsg(
                seq, t, self._mode, self.armed, self._mission_id, self._current_index, self._reached_index,
                np.array(ref, dtype=float), da, dr, float(self._thrust), np.array(self._torque, dtype=float),
            )
