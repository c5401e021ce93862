"""The autopilot: a small manager that steps the flight mode in force around a control law.

:class:`Autopilot` sits between the lockstep and a
:class:`controller.laws.base.Controller`. Every control period the controller
process calls :meth:`Autopilot.step` with the (estimated) state; commands,
missions and parameters arrive from the MAVLink adapter (zenoh queries, other
threads) through ``handle_*``. All timed behaviour runs on the simulated ``t``
given to ``step``, never on wall time, so it does not change with the
simulator's ``--speed``.

The parts, one job each:

- :mod:`~controller.autopilot.commander`: commands and sticks in, PX4's answer
  and the mode switch out, read from :mod:`~controller.autopilot.transitions`;
- :mod:`~controller.autopilot.modes`: one flight behaviour each (PX4's
  FlightTasks as the model);
- :mod:`~controller.autopilot.land_detector`: landed, lift-off, touchdown;
- :mod:`~controller.autopilot.failsafe`: geofence, battery, data link;
- :mod:`~controller.autopilot.store`: the mission, rally points and fence;
- :mod:`~controller.autopilot.telemetry`: the status and the record's row.

The manager switches modes (the mode's activation from the reference in
force, so no step reaches the control law), follows a finished mode to the
next one, falls back to HOLD (then LAND) when an automatic switch cannot
start, ends any flight the land detector sees touch down (idle, then
``COM_DISARM_LAND``) and disarms a vehicle armed without taking off for
``COM_DISARM_PRFLT`` (PX4's auto-disarm), resets the control law's observers
when a flying mode follows an idle one, holds the lock and keeps the events.

Choices:

- The control law is not run in the idle modes (DISARMED, ARMED: output
  ``(0, 0)``). Its observers are reset from the state at the first state
  received and when a flying mode starts from an idle one.
- A controller process that starts while the vehicle is in the air (a
  restart mid-flight) comes up in HOLD where the vehicle is, braking from the
  measured velocity, unless it was told to :meth:`track`.
- Mission items in commands and status are indices into ``MissionRequest.items``
  (the adapter maps them to MAVLink seqs); event texts name MAVLink seqs.
- Non-finite state: nothing is computed, the last output is held and an ERROR
  event is emitted (once until the state is finite again).
- Thread safety: one re-entrant lock held for each ``step`` and each
  ``handle_*`` (planning a mission takes milliseconds; the lockstep waits).

Event texts (``EventMsg.text``, source ``"controller"``) start with fixed
words a ground link may parse: ``"mode <NAME>"``, ``"armed"``, ``"disarmed"``,
``"reached item <seq>"``, ``"mission <id> accepted"``, ``"mission cleared"``,
``"mission finished"``, ``"takeoff complete"``, ``"touchdown"``.

Over 500 lines: the Autopilot is the one object the controller node, the flight log and the
adapter's queries talk to; its members are short delegations to the parts above, and this
docstring, the map of those parts and their events, is a fifth of the file.
"""

from __future__ import annotations

import math
import threading
from typing import TYPE_CHECKING

import numpy as np

from controller.autopilot.commander import Commander
from controller.autopilot.failsafe import Failsafes
from controller.autopilot.inputs import Snapshot, Stamped
from controller.autopilot.flightplan import FlightPlan
from controller.autopilot.land_detector import LandDetector, LandEvent
from controller.autopilot.mission.capability import CAPABILITY, Capability
from controller.autopilot.mission.validate import Mission, MissionError
from controller.autopilot.modes import REGISTRY
from controller.autopilot.modes.orbit import Orbit
from controller.autopilot.modes.base import FlightMode, ModeContext, ModeError, PlannedMode, Transition, state_reference
from controller.autopilot.settings import FlightSettings
from controller.autopilot import telemetry
from controller.autopilot.store import Store
from controller.laws.base import Controller
from controller.math.vec3 import all_finite as _all_finite
from controller.model.enums import Command, Mode, Result, Severity
from controller.model.state import REF_VEL
from controller.model.vehicle import VehicleModel
from controller.params import DataclassParams, ParamServer, param_table
from controller.trajectory.base import Trajectory
from controller.transport.wire import (
    AttitudeSetpointMsg,
    BatteryMsg,
    CommandRequest,
    EventMsg,
    FenceRequest,
    FollowTargetMsg,
    GroundLinkMsg,
    ManualControlMsg,
    MissionRequest,
    OffboardSetpointMsg,
    ParamReply,
    ParamRequest,
    RallyRequest,
    Reply,
    StatusMsg,
)

if TYPE_CHECKING:
    from controller.autopilot.modes.base import ModeParams

__all__ = ["Autopilot"]

_ZERO3 = np.zeros(3)


class Autopilot:
    """Flight modes, mission and parameters around a controller (module docstring).

    Parameters
    ----------
    controller : Controller
        The control law (its ``params()``/``set_param()`` are served too).
    nominal : VehicleModel
        The controller's nominal model (its weight scales attitude setpoints' thrust).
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
        self.store = Store(capability, self.event)
        self.ctx = ModeContext(settings, capability, self.store, self.event, hover_thrust_n=nominal.hover_thrust,
                               gravity=nominal.gravity)
        self.failsafes = Failsafes(self.store)
        self.land = LandDetector()
        self.commander = Commander(self)
        self._active: FlightMode = REGISTRY[Mode.DISARMED](self.ctx)
        self._ref: np.ndarray | None = None  # the reference of the last step flown
        self.thrust = 0.0
        self.torque = np.zeros(3)
        self._need_reset = False
        self._attitude_flown = False  # the last step flew an attitude setpoint
        self._bad_state = False
        self._bad_output = False
        self._armed_t = math.nan  # s, simulated: when the vehicle was last armed
        self._next: tuple = (None, math.nan, None)  # (trajectory, t, reference) sampled by prepare()
        #: Changes whenever what :meth:`log_status` says may have (a mode switch, an event): the flight log
        #: reads it every step and asks for the status only when it moved.
        self.log_version = 0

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
        return self.commander.shown

    @property
    def armed(self) -> bool:
        return self._active.mode != Mode.DISARMED

    @property
    def landed(self) -> bool:
        """The land detector's verdict (PX4's ``vehicle_land_detected.landed``)."""
        return self.land.landed

    @property
    def settings(self) -> FlightSettings:
        return self.ctx.settings

    @property
    def limits(self):
        return self.capability.limits

    @property
    def mission(self) -> Mission | None:
        return self.ctx.progress.mission

    @property
    def plan(self) -> FlightPlan | None:
        """The flight plan of the mode in force (None for an idle mode or TRACK)."""
        return self._active.plan if isinstance(self._active, PlannedMode) else None

    @property
    def reference(self) -> np.ndarray | None:
        """The reference of the last step flown (18,), None before the first or while idle."""
        return None if self._ref is None else self._ref.copy()

    @property
    def last_reference(self) -> np.ndarray | None:
        """The reference of the last step flown, not copied (the telemetry reads it every step)."""
        return self._ref

    @property
    def mission_current(self) -> int:
        return self.ctx.progress.current

    @property
    def mission_reached(self) -> int:
        return self.ctx.progress.reached

    def bind_estimator(self, health) -> None:
        """The estimator's ``health()`` (:class:`~controller.estimation.health.EstimatorHealth`), which the
        failsafe reads (:mod:`controller.autopilot.failsafe`): the controller process binds it."""
        with self._lock:
            self.failsafes.bind_estimator(health)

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
            self.switch(Mode.TRACK, trajectory, reset=self.ctx.x is not None and not self._active.flying)

    def step(self, seq: int, t: float, x: np.ndarray, on_ground: bool) -> tuple[float, np.ndarray]:
        """One control period: the command ``(thrust N, torque_body N m)`` for state ``x`` at ``t``."""
        with self._lock:
            x = np.array(x, dtype=np.float64)  # our own contiguous copy: the caller's array may change
            if not (math.isfinite(t) and _all_finite(x)):
                if not self._bad_state:
                    self._bad_state = True
                    self.event(Severity.ERROR, "non-finite state: holding the last command")
                return self.thrust, self.torque.copy()
            if self._bad_state:
                self._bad_state = False
                self.event(Severity.NOTICE, "state finite again")
            ctx = self.ctx
            first = ctx.x is None
            t, on_ground = float(t), bool(on_ground)
            ctx.now = Snapshot(t, x, on_ground)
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
                    self.follow(done)
            else:
                ref = None
                thrust, torque = 0.0, _ZERO3.copy()
                done = active.update(t, on_ground)
                if done is not None:
                    self.follow(done)
            self._land_step(t, on_ground, on_ground and ref is not None and self._climbing(ref, thrust))
            fs = self.failsafes.check(t, ctx, self._active.mode, self._active.flying)
            self._failsafe_events()
            if fs is not None:
                self.follow(fs, failsafe=fs.why)
            if not self._active.flying:  # touchdown, disarm or an idle mode this step
                thrust, torque = 0.0, _ZERO3.copy()
            thrust = float(thrust)
            if not math.isfinite(thrust + sum(np.asarray(torque).tolist())):
                if not self._bad_output:
                    self._bad_output = True
                    self.event(Severity.ERROR, "non-finite command from the controller: holding the last one")
                return self.thrust, self.torque.copy()
            self._bad_output = False
            if ref is not None:
                self._ref = ref
            self.thrust, self.torque = thrust, torque
            return thrust, torque

    def _climbing(self, ref: np.ndarray, thrust: float) -> bool:
        """Told to climb with more than low thrust (``LNDMC_LOW_T_THR``): ground contact does not count."""
        return ref[REF_VEL.start + 2] < 0.0 and thrust > self.ctx.settings.low_thrust * self.ctx.hover_thrust_n

    def _land_step(self, t: float, on_ground: bool, climbing: bool) -> None:
        """The land detector's verdict: a touchdown ends the flight; no takeoff since arming ends the arming."""
        event = self.land.update(t, on_ground, self.ctx.settings.touchdown_s, climbing)
        active = self._active
        if event is LandEvent.TOUCHDOWN and active.flying and active.mode != Mode.TRACK:
            self.follow(active.touched_down(t))
        if self.armed and not self.land.taken_off and active.mode != Mode.TRACK:
            delay = self.ctx.settings.disarm_preflight
            if delay > 0 and t - self._armed_t >= delay - 1e-9 and self.land.landed:
                self.switch(Mode.DISARMED, then=(Severity.INFO, f"disarmed: no takeoff for {delay:g} s"))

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
        self.land = LandDetector(landed=on_ground, contact_since=t if on_ground else None)
        if self._active.mode == Mode.DISARMED and not on_ground and self.resume_in_air:
            self.switch(Mode.HOLD, None, reset=False, ref=state_reference(x, moving=True))
            self.event(Severity.WARNING, "controller started in flight: holding where the vehicle is")

    # ------------------------------------------------------------------
    # Mode switching
    # ------------------------------------------------------------------
    def event(self, severity: Severity, text: str) -> None:
        self.events.append(EventMsg(severity, self.source, text))
        self.log_version += 1
        excess = len(self.events) - self.max_events
        if excess > 0:
            del self.events[:excess]

    def _failsafe_events(self) -> None:
        fs = self.failsafes
        if fs.events:
            for sev, text in fs.events:
                self.event(sev, text)
            fs.events.clear()

    def current_ref(self) -> np.ndarray:
        """The reference in force now (flying), or the measured state at rest (on the ground)."""
        if self._active.flying:
            if self._ref is not None:
                return self._ref.copy()
            return state_reference(self.ctx.x, moving=True)
        return state_reference(self.ctx.x)

    def switch(self, mode: Mode, params: "ModeParams" = None, *, why: str = "", reset: bool | None = None,
               ref: np.ndarray | None = None, then: tuple[Severity, str] | None = None,
               check_fence: bool = False) -> None:
        """Activate ``mode`` from the reference in force (``ref`` to override); raises :class:`ModeError`.

        ``reset`` (default: when a flying mode follows an idle one) re-initialises
        the controller's observers at the next step; ``then`` is an event said
        after the mode event.
        """
        new = REGISTRY[mode](self.ctx)
        if ref is None and self.ctx.x is not None:
            ref = self.current_ref()
        new.activate(self.ctx.t, ref, params)
        if check_fence and isinstance(new, PlannedMode | Orbit):
            why = self.store.leaves_fence(new.plan, self.ctx.t, self.ctx.settings)
            if why is not None:
                raise ModeError(Result.DENIED, why)
        old = self._active
        if reset is None:
            reset = new.flying and not old.flying
        old.deactivate()
        self._active = new
        if new.mode == Mode.DISARMED:
            self.commander.intent = None
        elif old.mode == Mode.DISARMED:
            self._armed_t = self.ctx.t
        self.log_version += 1
        if reset:
            self._need_reset = True
        if new.mode != old.mode:
            self.event(Severity.INFO, f"mode {new.mode.name}" + (f": {why}" if why else ""))
        if then is not None:
            self.event(*then)

    def follow(self, done: Transition, failsafe: str = "") -> None:
        """A mode finished: switch to the one it asks for; HOLD, then LAND, when that cannot start."""
        try:
            self.switch(done.mode, done.params, why=done.why, then=done.then)
            self._active.failsafe = failsafe
            return
        except ModeError as exc:
            self.event(Severity.WARNING, f"{done.mode.name} cannot start ({exc.text})")
        for fallback in (Mode.HOLD, Mode.LAND):
            if fallback == done.mode:
                continue
            try:
                self.switch(fallback, why="fallback")
                self._active.failsafe = failsafe
                return
            except ModeError as exc:
                self.event(Severity.WARNING, f"{fallback.name} cannot start ({exc.text})")

    # ------------------------------------------------------------------
    # Commands, missions, rally points, fence, streams
    # ------------------------------------------------------------------
    def handle_command(self, req: CommandRequest) -> Reply:
        """Answer a vehicle command (:mod:`controller.autopilot.commander`); changes take effect from the next step."""
        with self._lock:
            try:
                cmd = Command(req.command)
            except ValueError:
                return Reply(Result.UNSUPPORTED, f"unknown command {req.command!r}")
            try:
                return self.commander.handle(req)
            except (ModeError, MissionError) as exc:
                return Reply(exc.result, exc.text)
            except (ValueError, ArithmeticError) as exc:
                self.event(Severity.ERROR, f"{cmd.name} failed: {exc}")
                return Reply(Result.FAILED, str(exc))

    def handle_mission(self, req: MissionRequest) -> Reply:
        """Replace the mission whole, or answer why not (the held mission is then untouched)."""
        with self._lock:
            flying_it = self._active.mode == Mode.MISSION
            reply, replaced = self.store.mission(req, self.ctx.x, self.ctx.settings)
            if replaced and flying_it:
                self.switch(Mode.HOLD, why="mission replaced")
            return reply

    def handle_rally(self, req: RallyRequest) -> Reply:
        """Replace the rally points whole (RTL returns to the closest of them and home), or say why not."""
        with self._lock:
            return self.store.rally_points(req)

    def handle_fence(self, req: FenceRequest) -> Reply:
        """Replace the geofence whole, or say why not (the fence in force is then untouched)."""
        with self._lock:
            return self.store.geofence(req)

    def handle_battery(self, msg: BatteryMsg) -> None:
        """The simulated pack's state (its charge feeds the battery failsafe)."""
        with self._lock:
            self.failsafes.battery_update(msg.remaining)
            self.ctx.battery = Stamped(msg, self.ctx.t)

    def handle_setpoint(self, msg) -> None:
        """A stream sample from the ground (sticks, offboard setpoints, the target to follow), kept with the
        simulated time it came."""
        with self._lock:
            ctx = self.ctx
            if isinstance(msg, ManualControlMsg):
                ctx.sticks = Stamped(msg, ctx.t)
                self.commander.sticks(msg)
            elif isinstance(msg, (OffboardSetpointMsg, AttitudeSetpointMsg)):
                ctx.offboard_prev, ctx.offboard = ctx.offboard, Stamped(msg, ctx.t)
            elif isinstance(msg, FollowTargetMsg):
                ctx.follow_target = Stamped(msg, ctx.t)
            elif isinstance(msg, GroundLinkMsg):
                self.failsafes.heartbeat(ctx.t)
                self._failsafe_events()

    # ------------------------------------------------------------------
    # Parameters
    # ------------------------------------------------------------------
    def _param_server(self) -> ParamServer:
        """The control law's gains, then the vehicle settings (``FlightSettings``), as one table."""
        return ParamServer(self.controller, DataclassParams(self.ctx, "settings"))

    def params(self) -> list[tuple[str, float]]:
        """The controller's parameters, then the vehicle settings, in table order."""
        return self._param_server().params()

    def handle_param(self, req: ParamRequest) -> ParamReply:
        with self._lock:
            return self._param_server().handle(req)

    # ------------------------------------------------------------------
    # Telemetry
    # ------------------------------------------------------------------
    def record_row(self, seq: int, t: float) -> tuple:
        """The full-rate record's row of the last step (:func:`controller.autopilot.telemetry.record_row`)."""
        with self._lock:
            return telemetry.record_row(self)

    def status(self, seq: int, t: float) -> StatusMsg:
        """What the autopilot is doing, for the ground (:func:`controller.autopilot.telemetry.status_message`)."""
        with self._lock:
            return telemetry.status_message(self, seq, t)

    # ------------------------------------------------------------------
    # The flight log (controller.flightlog)
    # ------------------------------------------------------------------
    def log_status(self) -> tuple[Mode, bool, bool, int]:
        """For the log's vehicle_status (:func:`controller.autopilot.telemetry.log_status`);
        :attr:`log_version` moves whenever it may have changed."""
        with self._lock:
            return telemetry.log_status(self)

    def log_setpoint(self) -> tuple:
        """The setpoints of the last step, for the log (:func:`controller.autopilot.telemetry.log_setpoint`)."""
        with self._lock:
            return telemetry.log_setpoint(self)

    def param_types(self) -> dict[str, bool]:
        """Each parameter of :meth:`params` -> whether it is a whole number (an option: int32 in a log)."""
        specs = list(param_table(type(self.controller.gains))) if hasattr(self.controller, "gains") else []
        return {p.name: bool(p.integer) for p in specs + list(param_table(FlightSettings))}

    def thrust_norm(self) -> float:
        """The thrust of the last step as PX4 normalises it (``MPC_THR_HOVER`` at the nominal hover), in [0, 1]."""
        hover = self.ctx.hover_thrust_n
        if not hover > 0:
            return 0.0
        return min(max(self.thrust / hover * self.ctx.settings.hover_thrust, 0.0), 1.0)
