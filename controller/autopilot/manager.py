"""The autopilot: arming, the flight modes, missions, parameters and events around a control law.

:class:`Autopilot` sits between the lockstep and a
:class:`controller.laws.base.Controller`. Every control period the controller
process calls :meth:`Autopilot.step` with the plant state; commands, missions
and parameters arrive from the MAVLink adapter (zenoh queries, other threads)
through ``handle_*``. All timed behaviour runs on the simulated ``t`` given to
``step``, never on wall time, so it does not change with the simulator's
``--speed``.

The flight behaviours are :mod:`controller.autopilot.modes` (one class each,
PX4's FlightTasks as the model); the autopilot is their manager, as PX4's
flight mode manager and commander are: it turns a command into a mode switch
(the mode's parameter check, then the flying, arming and ground preconditions,
then its activation from the reference in force, so no step reaches the control
law), follows a finished mode to the next one, falls back to HOLD (then LAND)
when an automatic switch cannot start, resets the control law's observers
when the vehicle leaves the idle modes, holds the lock, and keeps the event
list.

Choices:

- The controller's observers are reset from the state at the first state
  received and when a flying mode starts from an idle one (takeoff, mission
  start on the ground, armed in the air, track). The control law is not run
  in the idle modes (DISARMED, ARMED: output ``(0, 0)``).
- A controller process that starts while the vehicle is in the air (a
  restart mid-flight) comes up in HOLD where the vehicle is, braking from the
  measured velocity, unless it was told to :meth:`track`.
- A mission upload replaces the held mission whole or not at all. Replaced
  while flying it (MISSION), the vehicle switches to HOLD (stopping smoothly)
  and waits for a new MISSION_START: a new mission is never flown unasked.
- Mission item numbers in commands and status are indices into
  ``MissionRequest.items`` (the adapter maps them to MAVLink seqs):
  MISSION_START ``p1 >= 0`` starts at item ``p1``, ``p1 < 0`` at the current
  item; SET_MISSION_CURRENT ``p1`` makes item ``p1`` current (while flying the
  mission it re-plans from there at once). Event texts name MAVLink seqs.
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
from typing import Any, Callable

import numpy as np

from controller.autopilot.failsafe import Failsafes
from controller.autopilot.fence import Fence, FenceError
from controller.autopilot.mission.capability import CAPABILITY, Capability
from controller.autopilot.flightplan import FlightPlan
from controller.autopilot.mission.validate import Mission, MissionError, flown_targets, validate
from controller.autopilot.modes import REGISTRY
from controller.autopilot.modes.base import (
    FlightMode,
    MissionProgress,
    ModeContext,
    ModeError,
    PlannedMode,
    Transition,
    state_reference,
)
from controller.autopilot.modes.hold import Reposition
from controller.autopilot.modes.mission import MissionStart
from controller.autopilot.modes.orbit import OrbitRequest
from controller.autopilot.settings import FlightSettings
from controller.laws.base import Controller
from controller.math.vec3 import all_finite as _all_finite
from controller.model.enums import Command, Mode, Result, Severity, StatusFlag
from controller.model.state import POS, REFERENCE_SIZE
from controller.model.vehicle import VehicleModel
from controller.params import param_table, with_param
from controller.trajectory.base import Trajectory
from controller.transport.wire import (
    CommandRequest,
    EventMsg,
    AttitudeSetpointMsg,
    BatteryMsg,
    FenceRequest,
    GroundLinkMsg,
    ManualControlMsg,
    OffboardSetpointMsg,
    MissionRequest,
    ParamOp,
    ParamReply,
    ParamRequest,
    RallyRequest,
    Reply,
    StatusMsg,
)

__all__ = ["Autopilot"]

_ZERO3 = np.zeros(3)


class Autopilot:
    """Flight modes, mission and parameters around a controller (module docstring).

    Parameters
    ----------
    controller : Controller
        The control law (its ``params()``/``set_param()`` are served too).
    nominal : VehicleModel
        The controller's nominal model (kept for the node; the autopilot idles at 0 N).
    settings : FlightSettings
        Initial vehicle settings (PX4-named parameters: ``MIS_TAKEOFF_ALT``, ``MPC_*``, ``RTL_*``, ...).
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
        self.capability = capability
        self.resume_in_air = resume_in_air
        self.source = source
        self.max_events = max_events
        self.events: list[EventMsg] = []
        self._lock = threading.RLock()
        self._progress = MissionProgress()
        self._ctx = ModeContext(settings, capability, self._progress, self._event, hover_thrust_n=nominal.hover_thrust)
        self._active: FlightMode = REGISTRY[Mode.DISARMED](self._ctx)
        self._ref: np.ndarray | None = None  # the reference of the last step flown
        self._thrust = 0.0
        self._torque = np.zeros(3)
        self._need_reset = False
        self._attitude_flown = False  # the last step flew an attitude setpoint
        self._failsafes = Failsafes()
        self._bad_state = False
        self._bad_output = False
        self._next: tuple = (None, math.nan, None)  # (trajectory, t, reference) sampled by prepare()
        self._intent: tuple[Mode, Any] | None = None  # a mode chosen on the ground, flown once armed (PX4)
        self._failsafe = False  # the mode in force is a failsafe's action (PX4's vehicle_status.failsafe)
        #: Changes whenever what :meth:`log_status` says may have (a mode switch, an event): the flight log
        #: reads it every step and asks for the status only when it moved.
        self.log_version = 0
        self._commands: dict[Command, Callable[[CommandRequest], Reply]] = {
            Command.ARM: self._arm,
            Command.DISARM: self._disarm,
            Command.TAKEOFF: self._takeoff,
            Command.LAND: lambda req: self._fly_mode(Mode.LAND, "already landing"),
            Command.HOLD: lambda req: self._fly_mode(Mode.HOLD, "already holding"),
            Command.MISSION_START: self._mission_start,
            Command.SET_MISSION_CURRENT: self._mission_start,
            Command.RETURN: lambda req: self._fly_mode(Mode.RTL, "already returning"),
            Command.REPOSITION: self._reposition,
            Command.ORBIT: self._orbit,
            Command.SET_MODE: self._set_mode,
        }

    # ------------------------------------------------------------------
    # Read-only views
    # ------------------------------------------------------------------
    @property
    def mode(self) -> Mode:
        return self._active.mode

    @property
    def active_mode(self) -> FlightMode:
        """The flight mode in force."""
        return self._active

    @property
    def shown_mode(self) -> Mode:
        """The mode the ground sees: the one in force, or on the ground the one chosen to fly once armed."""
        if self._intent is not None and not self._active.flying:
            return self._intent[0]
        return self._active.mode

    @property
    def armed(self) -> bool:
        return self._active.mode != Mode.DISARMED

    @property
    def settings(self) -> FlightSettings:
        return self._ctx.settings

    @property
    def limits(self):
        return self.capability.limits

    @property
    def mission(self) -> Mission | None:
        return self._progress.mission

    @property
    def plan(self) -> FlightPlan | None:
        """The flight plan of the mode in force (None for an idle mode or TRACK)."""
        return self._active.plan if isinstance(self._active, PlannedMode) else None

    @property
    def reference(self) -> np.ndarray | None:
        """The reference of the last step flown (18,), None before the first or while idle."""
        return None if self._ref is None else self._ref.copy()

    @property
    def mission_current(self) -> int:
        return self._progress.current

    @property
    def mission_reached(self) -> int:
        return self._progress.reached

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
            self._switch(Mode.TRACK, trajectory, reset=self._ctx.x is not None and not self._active.flying)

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
            ctx = self._ctx
            first = ctx.x is None
            ctx.x = x
            ctx.t = t = float(t)
            ctx.on_ground = on_ground = bool(on_ground)
            if first:
                self._first_state(t, x, on_ground)
            active = self._active
            if active.flying:
                att = active.attitude_setpoint
                if att is not None:  # an attitude setpoint into the rotational loop
                    self._attitude_flown = True
                    ref = state_reference(x, moving=True)
                    thrust, torque = self.controller.update_attitude(t, x, *att)
                else:
                    if self._need_reset or self._attitude_flown:
                        self.controller.reset(t, x)  # the translational observers did not run meanwhile
                        self._need_reset = self._attitude_flown = False
                    traj = active.trajectory
                    nxt_traj, nxt_t, nxt_ref = self._next
                    ref = nxt_ref if nxt_traj is traj and nxt_t == t else traj.sample(t)
                    thrust, torque = self.controller.update(t, x, ref)
                done = active.update(t, on_ground)
                if done is not None:
                    self._follow(done)
                    if not self._active.flying:  # touchdown in this step
                        thrust, torque = 0.0, _ZERO3.copy()
            else:
                ref = None
                thrust, torque = 0.0, _ZERO3.copy()
                done = active.update(t, on_ground)
                if done is not None:
                    self._follow(done)
            fs = self._failsafes.check(t, ctx, self._active.mode, self._active.flying)
            self._failsafe_events()
            if fs is not None:
                self._follow(fs)
                if not self._active.flying:
                    thrust, torque = 0.0, _ZERO3.copy()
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
            active = self._active
            if not active.flying:
                return
            traj = active.trajectory
            if traj is not None:
                self._next = (traj, t, traj.sample(t))

    def _first_state(self, t: float, x: np.ndarray, on_ground: bool) -> None:
        self.controller.reset(t, x)
        self._need_reset = False
        if self._active.mode == Mode.DISARMED and not on_ground and self.resume_in_air:
            self._switch(Mode.HOLD, None, reset=False, ref=state_reference(x, moving=True))
            self._event(Severity.WARNING, "controller started in flight: holding where the vehicle is")

    # ------------------------------------------------------------------
    # Mode switching
    # ------------------------------------------------------------------
    def _event(self, severity: Severity, text: str) -> None:
        self.events.append(EventMsg(severity, self.source, text))
        self.log_version += 1
        excess = len(self.events) - self.max_events
        if excess > 0:
            del self.events[:excess]

    def _failsafe_events(self) -> None:
        fs = self._failsafes
        if fs.events:
            for sev, text in fs.events:
                self._event(sev, text)
            fs.events.clear()

    def _current_ref(self) -> np.ndarray:
        """The reference in force now (flying), or the measured state at rest (on the ground)."""
        if self._active.flying:
            if self._ref is not None:
                return self._ref.copy()
            return state_reference(self._ctx.x, moving=True)
        return state_reference(self._ctx.x)

    def _switch(self, mode: Mode, params: Any = None, *, why: str = "", reset: bool | None = None,
                ref: np.ndarray | None = None, then: tuple[Severity, str] | None = None,
                check_fence: bool = False) -> None:
        """Activate ``mode`` from the reference in force (``ref`` to override); raises :class:`ModeError`.

        ``reset`` (default: when a flying mode follows an idle one) re-initialises
        the controller's observers at the next step; ``then`` is an event said
        after the mode event.
        """
        new = REGISTRY[mode](self._ctx)
        if ref is None and self._ctx.x is not None:
            ref = self._current_ref()
        new.activate(self._ctx.t, ref, params)
        if check_fence:
            self._inside_fence(new)
        old = self._active
        if reset is None:
            reset = new.flying and not old.flying
        old.deactivate()
        self._active = new
        self._failsafe = False  # a failsafe's own switch sets it again (_follow)
        self.log_version += 1
        if new.flying or new.mode == Mode.DISARMED:
            self._intent = None
        if reset:
            self._need_reset = True
        if new.mode != old.mode:
            self._event(Severity.INFO, f"mode {new.mode.name}" + (f": {why}" if why else ""))
        if then is not None:
            self._event(*then)

    def _inside_fence(self, mode: FlightMode) -> None:
        """Refuse (DENIED) a mode whose planned reference leaves the geofence, before it is flown (PX4 does)."""
        fs, s = self._failsafes, self._ctx.settings
        plan = getattr(mode, "plan", None)
        if plan is None or (fs.fence.empty and s.gf_max_hor <= 0 and s.gf_max_ver <= 0):
            return
        t0 = self._ctx.t
        t1 = plan.t_end if math.isfinite(plan.t_end) else plan.trajectory.duration
        ts = np.linspace(t0, max(t1, t0) + 1.0, int(min(5000, max(2, (t1 - t0) * 5 + 2))))
        hit = fs.fence.first_breach(plan.trajectory.sample_many(ts)[:, 0:3], s.gf_max_hor, s.gf_max_ver)
        if hit is not None:
            k, why = hit
            raise ModeError(Result.DENIED, f"would leave the geofence ({why}) {ts[k] - t0:.0f} s on")

    def _follow(self, done: Transition) -> None:
        """A mode finished: switch to the one it asks for; HOLD, then LAND, when that cannot start."""
        try:
            self._switch(done.mode, done.params, why=done.why, then=done.then)
            self._failsafe = done.failsafe
            return
        except ModeError as exc:
            self._event(Severity.WARNING, f"{done.mode.name} cannot start ({exc.text})")
        for fallback in (Mode.HOLD, Mode.LAND):
            if fallback == done.mode:
                continue
            try:
                self._switch(fallback, why="fallback")
                self._failsafe = done.failsafe
                return
            except ModeError as exc:
                self._event(Severity.WARNING, f"{fallback.name} cannot start ({exc.text})")

    def _precondition(self, cls: type[FlightMode]) -> Reply | None:
        """PX4's commander checks before a mode starts: armed, flying, on the ground."""
        mode = self._active.mode
        if cls.needs_flying and not self._active.flying:
            return Reply(Result.DENIED, "not flying")
        if cls.needs_armed and mode == Mode.DISARMED:
            return Reply(Result.DENIED, "not armed")
        if cls.from_ground and (mode != Mode.ARMED or self._ctx.x is None):
            return Reply(Result.DENIED, "already flying")
        return None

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
            handler = self._commands.get(cmd)
            if handler is None:
                return Reply(Result.UNSUPPORTED, f"{cmd.name} not handled")
            try:
                return handler(req)
            except (ModeError, MissionError) as exc:
                return Reply(exc.result, exc.text)
            except (ValueError, ArithmeticError) as exc:
                self._event(Severity.ERROR, f"{cmd.name} failed: {exc}")
                return Reply(Result.FAILED, str(exc))

    def _arm(self, req: CommandRequest) -> Reply:
        ctx = self._ctx
        if self._active.mode != Mode.DISARMED:
            return Reply(Result.ACCEPTED, "already armed")
        if ctx.x is None and not req.force:
            return Reply(Result.DENIED, "no vehicle state yet")
        if ctx.in_air:
            if not req.force:
                return Reply(Result.DENIED, "in the air: arming refused (force to override)")
            self._event(Severity.WARNING, "armed in the air (forced)")
            self._switch(Mode.HOLD, reset=True, ref=state_reference(ctx.x, moving=True))
            return Reply(Result.ACCEPTED, "armed in the air: holding")
        intent = self._intent
        self._switch(Mode.ARMED, None, then=(Severity.INFO, "armed"))
        self._intent = intent
        if intent is not None:
            return self._fly_intent(*intent)
        return Reply(Result.ACCEPTED)

    def _fly_intent(self, mode: Mode, params: Any) -> Reply:
        """Armed on the ground in a mode chosen before arming: TAKEOFF and MISSION start, OFFBOARD takes the stream,
        HOLD waits on the ground (PX4 does the same)."""
        try:
            if mode == Mode.TAKEOFF:
                self._switch(Mode.TAKEOFF, params)
            elif mode == Mode.MISSION:
                reply = self._mission_start(CommandRequest(Command.MISSION_START, False, -1.0))
                if reply.result != Result.ACCEPTED:
                    self._intent = None
                    self._event(Severity.WARNING, f"mission cannot start: {reply.text}")
                return Reply(Result.ACCEPTED, "armed: " + reply.text)
            elif mode == Mode.OFFBOARD:
                self._switch(Mode.OFFBOARD)
        except (ModeError, MissionError) as exc:
            self._intent = None
            self._event(Severity.WARNING, f"{mode.name} cannot start: {exc.text}")
            return Reply(Result.ACCEPTED, f"armed; {mode.name} cannot start ({exc.text})")
        return Reply(Result.ACCEPTED, f"armed: {mode.name}")

    def _intend(self, mode: Mode, params: Any = None) -> Reply:
        """Choose ``mode`` on the ground, disarmed: shown at once, flown once armed."""
        if self._intent is None or self._intent[0] != mode:
            self._event(Severity.INFO, f"mode {mode.name}: starts when armed")
        self._intent = (mode, params)
        return Reply(Result.ACCEPTED, f"{mode.name} once armed")

    def _disarm(self, req: CommandRequest) -> Reply:
        mode = self._active.mode
        if mode == Mode.DISARMED:
            return Reply(Result.ACCEPTED, "already disarmed")
        in_flight = self._ctx.in_air and mode != Mode.ARMED
        if in_flight and not req.force:
            return Reply(Result.DENIED, "in the air: disarming refused (force to override)")
        said = (Severity.WARNING, "disarmed in the air (forced)") if in_flight else (Severity.INFO, "disarmed")
        self._switch(Mode.DISARMED, then=said)
        return Reply(Result.ACCEPTED)

    def _takeoff(self, req: CommandRequest) -> Reply:
        cls = REGISTRY[Mode.TAKEOFF]
        alt = cls(self._ctx).check_altitude(req.p1)
        if self._active.mode == Mode.DISARMED and self._ctx.x is not None and not self._ctx.in_air:
            return self._intend(Mode.TAKEOFF, alt)  # QGroundControl: takeoff, then arm
        refused = self._precondition(cls)
        if refused is not None:
            return refused
        self._switch(Mode.TAKEOFF, alt)
        return Reply(Result.ACCEPTED, f"taking off to {alt:g} m")

    def _fly_mode(self, mode: Mode, already: str) -> Reply:
        """A mode without parameters (HOLD, LAND) from flight."""
        refused = self._precondition(REGISTRY[mode])
        if refused is not None:
            return refused
        if self._active.mode == mode:
            return Reply(Result.ACCEPTED, already)
        self._switch(mode)
        return Reply(Result.ACCEPTED)

    def _reposition(self, req: CommandRequest) -> Reply:
        """DO_REPOSITION (PX4): go to a point and hold there; all of north, east, down NaN: pause (hold here)."""
        refused = self._precondition(REGISTRY[Mode.HOLD])
        if refused is not None:
            return refused
        change_mode = math.isfinite(req.p6) and int(req.p6) & 1
        if self._active.mode != Mode.HOLD and not change_mode:
            return Reply(Result.DENIED, "not in hold: set the change-mode flag to go there")
        target = (req.p3, req.p4, req.p5)
        if all(math.isnan(v) for v in target):
            self._switch(Mode.HOLD)
            return Reply(Result.ACCEPTED, "holding here")
        self._switch(Mode.HOLD, Reposition(target, req.p1 if req.p1 > 0 else math.nan, req.p2), check_fence=True)
        return Reply(Result.ACCEPTED, "going there")

    def _orbit(self, req: CommandRequest) -> Reply:
        """DO_ORBIT: a new circle, or a change of the one being flown (from the reference in force)."""
        refused = self._precondition(REGISTRY[Mode.ORBIT])
        if refused is not None:
            return refused
        orbit = OrbitRequest(req.p1, req.p2, req.p3, (req.p4, req.p5), req.p6)
        if self._active.mode == Mode.ORBIT:
            self._active.apply(self._ctx.t, self._current_ref(), orbit)
        else:
            self._switch(Mode.ORBIT, orbit, check_fence=True)
        a = self._active
        return Reply(Result.ACCEPTED, f"orbit of {abs(a.radius):g} m at {a.speed:g} m/s")

    def _set_mode(self, req: CommandRequest) -> Reply:
        """A mode by its number, as a ground station's mode menu asks for it (DO_SET_MODE, SET_MODE).

        In the air: the mode, from the reference in force (MISSION resumes at
        its current item, TAKEOFF is refused). On the ground, as PX4: TAKEOFF,
        MISSION, HOLD and OFFBOARD may be chosen while disarmed (shown at once,
        flown once armed); armed on the ground, TAKEOFF and MISSION start now and
        OFFBOARD flies the stream; the stick modes, LAND and RTL need a flight.
        """
        try:
            mode = Mode(int(req.p1)) if math.isfinite(req.p1) else None
        except ValueError:
            mode = None
        settable = (Mode.TAKEOFF, Mode.MISSION, Mode.HOLD, Mode.LAND, Mode.RTL, Mode.POSITION, Mode.ALTITUDE,
                    Mode.OFFBOARD)
        if mode not in settable:
            return Reply(Result.UNSUPPORTED, f"mode {req.p1:g} cannot be set this way")
        active = self._active
        if mode == Mode.TAKEOFF:
            return self._takeoff(CommandRequest(Command.TAKEOFF, False, math.nan))
        if active.mode == Mode.DISARMED and self._ctx.x is not None and not self._ctx.in_air:
            if mode == Mode.MISSION and (self._progress.mission is None or not self._progress.mission.items):
                return Reply(Result.DENIED, "no mission")
            if mode == Mode.OFFBOARD:
                REGISTRY[Mode.OFFBOARD](self._ctx).activate(self._ctx.t, self._current_ref())  # a stream, now?
            if mode in (Mode.MISSION, Mode.HOLD, Mode.OFFBOARD):
                return self._intend(mode)
        if mode == Mode.MISSION:
            if active.mode == Mode.MISSION:
                return Reply(Result.ACCEPTED, "already in MISSION")
            return self._mission_start(CommandRequest(Command.MISSION_START, False, -1.0))
        if mode == Mode.HOLD and active.mode == Mode.ARMED:
            return self._intend(Mode.HOLD)
        return self._fly_mode(mode, f"already in {mode.name}")

    def _mission_start(self, req: CommandRequest) -> Reply:
        """MISSION_START and SET_MISSION_CURRENT (module docstring)."""
        progress = self._progress
        m = progress.mission
        setting_current = req.command == Command.SET_MISSION_CURRENT
        if m is None or not m.items:
            return Reply(Result.DENIED, "no mission")
        if req.p1 < 0 or not math.isfinite(req.p1):
            if setting_current:
                return Reply(Result.INVALID, f"no item {req.p1:g}")
            idx = min(max(progress.current, 0), len(m.items) - 1)
        else:
            idx = int(req.p1)
        if not 0 <= idx < len(m.items):
            return Reply(Result.INVALID, f"no item {req.p1:g} in a mission of {len(m.items)}")
        mode = self._active.mode
        if setting_current and mode != Mode.MISSION:
            progress.current = idx
            return Reply(Result.ACCEPTED, f"current item {idx} (seq {m.items[idx].seq})")
        if self._ctx.x is None:
            return Reply(Result.DENIED, "no vehicle state yet")
        if mode == Mode.DISARMED:  # PX4: MISSION_START switches to the mission and arms
            self._intent = None
            armed = self._arm(CommandRequest(Command.ARM))
            if self._active.mode != Mode.ARMED:
                return armed
            mode = Mode.ARMED
        start = MissionStart(idx, on_ground=mode == Mode.ARMED, restart=not setting_current)
        if setting_current:
            self._active.apply(self._ctx.t, self._current_ref(), start)
        else:
            self._switch(Mode.MISSION, start, check_fence=True)
        return Reply(Result.ACCEPTED, f"mission from item {idx} (seq {m.items[idx].seq})")

    # ------------------------------------------------------------------
    # Missions
    # ------------------------------------------------------------------
    def handle_mission(self, req: MissionRequest) -> Reply:
        """Replace the mission whole, or answer why not (the held mission is then untouched)."""
        with self._lock:
            x = self._ctx.x
            pos = x[POS] if x is not None else np.zeros(3)
            try:
                m = validate(req, pos, self.capability)
            except MissionError as exc:
                return Reply(exc.result, exc.text)
            except (TypeError, ValueError, AttributeError) as exc:
                return Reply(Result.INVALID, f"malformed mission: {exc}")
            fs, s = self._failsafes, self._ctx.settings
            targets = flown_targets(m.items, pos)
            hit = fs.fence.first_breach([p for _, p in targets], s.gf_max_hor, s.gf_max_ver) if targets else None
            if hit is not None:
                item = m.items[targets[hit[0]][0]]
                return Reply(Result.DENIED, f"item seq {item.seq} is outside the geofence ({hit[1]})")
            progress = self._progress
            flying_it = self._active.mode == Mode.MISSION
            progress.mission_id = m.mission_id
            progress.reached = -1
            if not m.items:
                progress.mission = None
                progress.current = -1
                self._event(Severity.INFO, "mission cleared")
            else:
                progress.mission = m
                progress.current = 0
                self._event(Severity.INFO, f"mission {m.mission_id} accepted: {len(m.items)} items")
            if flying_it:
                self._switch(Mode.HOLD, why="mission replaced")
            return Reply(Result.ACCEPTED, f"{len(m.items)} items")

    # ------------------------------------------------------------------
    # Rally points, sticks
    # ------------------------------------------------------------------
    def handle_rally(self, req: RallyRequest) -> Reply:
        """Replace the rally points whole (RTL returns to the closest of them and home), or say why not."""
        with self._lock:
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
            self._ctx.rally = tuple(tuple(float(v) for v in p) for p in req.points)
            self._event(Severity.INFO, f"{len(req.points)} rally points" if req.points else "rally points cleared")
            return Reply(Result.ACCEPTED, f"{len(req.points)} rally points")

    def handle_fence(self, req: FenceRequest) -> Reply:
        """Replace the geofence whole, or say why not (the fence in force is then untouched)."""
        with self._lock:
            try:
                fence = Fence.build(req.zones, req.return_ned, self.capability.limits.max_range_m)
            except FenceError as exc:
                return Reply(Result.INVALID, exc.text)
            self._failsafes.fence = fence
            self._event(Severity.INFO, f"geofence: {len(fence.zones)} zones" if fence.zones else "geofence cleared")
            return Reply(Result.ACCEPTED, f"{len(fence.zones)} zones")

    def handle_battery(self, msg: BatteryMsg) -> None:
        """The simulated pack's state (its charge feeds the battery failsafe)."""
        with self._lock:
            self._failsafes.battery_update(msg.remaining)
            self._ctx.battery = msg

    def handle_setpoint(self, msg) -> None:
        """A stream sample from the ground (sticks, offboard setpoints), kept with the simulated time it came."""
        with self._lock:
            ctx = self._ctx
            if isinstance(msg, ManualControlMsg):
                ctx.manual = msg
                ctx.manual_t = ctx.t
            elif isinstance(msg, (OffboardSetpointMsg, AttitudeSetpointMsg)):
                ctx.offboard_prev, ctx.offboard_prev_t = ctx.offboard, ctx.offboard_t
                ctx.offboard, ctx.offboard_t = msg, ctx.t
            elif isinstance(msg, GroundLinkMsg):
                self._failsafes.heartbeat(ctx.t)
                self._failsafe_events()

    # ------------------------------------------------------------------
    # Parameters
    # ------------------------------------------------------------------
    def _settings_params(self) -> list[tuple[str, float]]:
        s = self._ctx.settings
        return [(p.name, float(getattr(s, p.field))) for p in param_table(FlightSettings)]

    def params(self) -> list[tuple[str, float]]:
        """The controller's parameters, then the vehicle settings, in table order."""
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
                    self._ctx.settings = with_param(self._ctx.settings, req.name, value)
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
    def record_row(self, seq: int, t: float) -> tuple:
        """The full-rate record's row of the last step (:data:`~controller.transport.record.CONTROL_COLUMNS`).

        The same numbers as :meth:`status` (mode, armed, mission id, current
        and reached item, reference position and yaw, ESO estimates), read
        without building a message: it is called every control period when
        the controller records.
        """
        with self._lock:
            a = self._active
            mode = a.mode
            ref = self._ref
            if ref is None or mode in (Mode.DISARMED, Mode.ARMED):
                x = self._ctx.x
                ref = state_reference(x) if x is not None else np.zeros(REFERENCE_SIZE)
            try:
                d = self.controller.diagnostics()
                da, dr = d.dist_accel_ned.tolist(), d.dist_rot.tolist()
            except Exception:  # a controller that has not run yet
                da = dr = [0.0, 0.0, 0.0]
            p = self._progress
            r = ref[0:3].tolist()
            return (int(mode), 1 if mode != Mode.DISARMED else 0, p.mission_id, p.current, p.reached,
                    r[0], r[1], r[2], float(ref[15]), da[0], da[1], da[2], dr[0], dr[1], dr[2])

    def status(self, seq: int, t: float) -> StatusMsg:
        """What the autopilot is doing, for the ground (all fields finite)."""
        with self._lock:
            x = self._ctx.x
            if self._ref is not None and self._active.mode not in (Mode.DISARMED, Mode.ARMED):
                ref = self._ref
            elif x is not None:
                ref = state_reference(x)
            else:
                ref = np.zeros(REFERENCE_SIZE)
            try:
                d = self.controller.diagnostics()
                diag = [np.asarray(v, float) for v in (d.dist_accel_ned, d.dist_rot, d.sigma_d, d.omega_d_body)]
            except Exception:  # a controller that has not run yet
                diag = [np.zeros(3)] * 4
            da, dr, sigma_d, omega_d = (v if v.shape == (3,) and np.all(np.isfinite(v)) else np.zeros(3)
                                        for v in diag)
            p = self._progress
            a = self._active
            target = np.array(a.target_ned if a.target_ned is not None else (0.0, 0.0, 0.0), dtype=float)
            return StatusMsg(
                seq, t, self.shown_mode, self.armed, p.mission_id, p.current, p.reached,
                np.array(ref, dtype=float), da, dr, float(self._thrust), np.array(self._torque, dtype=float),
                target, float(a.orbit_radius), sigma_d, omega_d, self._status_flags(), self._thrust_norm(),
            )

    # ------------------------------------------------------------------
    # The flight log (controller.flightlog)
    # ------------------------------------------------------------------
    def log_status(self) -> tuple[Mode, bool, bool, int]:
        """(mode in force, armed, flying a failsafe's action, :class:`StatusFlag` bits), for the log's
        vehicle_status; :attr:`log_version` moves whenever it may have changed."""
        with self._lock:
            mode = self._active.mode
            return mode, mode != Mode.DISARMED, self._failsafe, int(self._status_flags())

    def log_setpoint(self) -> tuple:
        """The setpoints of the last step, for the log's setpoint topics.

        ``(reference, sigma_d, omega_d_body, dist_accel_ned, dist_rot, thrust_norm, torque_norm)``:
        the reference flown (18 floats, :mod:`controller.model.state`; None when the law did not run:
        idle on the ground), the law's desired attitude (MRP) and rate (rad/s), the ESO estimates
        (m/s^2 NED, rad/s^2 body), the thrust command as PX4 normalises it (:meth:`_thrust_norm`) and
        the torque command over the airframe's largest torque (``VehicleModel.torque_max``, per axis;
        not clipped, so a saturating command shows above 1).
        """
        with self._lock:
            ref = self._ref.tolist() if self._ref is not None and self._active.flying else None
            try:
                da, dr, sd, wd = self.controller.log_diagnostics()
                diag = (sd, wd, da, dr)
            except Exception:  # a controller that has not run yet
                diag = ([0.0] * 3,) * 4
            tmax = self.nominal.torque_max
            tau = [float(v) / tmax for v in np.asarray(self._torque, dtype=float).tolist()]
            return (ref, *diag, self._thrust_norm(), tau)

    def param_types(self) -> dict[str, bool]:
        """Each parameter of :meth:`params` -> whether it is a whole number (an option: int32 in a log)."""
        specs = list(param_table(type(self.controller.gains))) if hasattr(self.controller, "gains") else []
        return {p.name: bool(p.integer) for p in specs + list(param_table(FlightSettings))}

    def _thrust_norm(self) -> float:
        """The thrust of the last step as PX4 normalises it (``MPC_THR_HOVER`` at the nominal hover), in [0, 1]."""
        hover = self._ctx.hover_thrust_n
        if not hover > 0:
            return 0.0
        return min(max(self._thrust / hover * self._ctx.settings.hover_thrust, 0.0), 1.0)

    def _status_flags(self) -> StatusFlag:
        fs, s = self._failsafes, self._ctx.settings
        flags = StatusFlag(0)
        if not fs.fence.empty or s.gf_max_hor > 0 or s.gf_max_ver > 0:
            flags |= StatusFlag.FENCE_ENABLED
        if fs.breached is not None:
            flags |= StatusFlag.FENCE_BREACHED
        if fs.gcs_lost:
            flags |= StatusFlag.DATA_LINK_LOST
        if fs.battery.level >= 1:
            flags |= StatusFlag.BATTERY_LOW
        if fs.battery.level >= 2:
            flags |= StatusFlag.BATTERY_CRITICAL
        return flags
