"""The flight-mode interface: one class per flight behaviour, owning its reference.

PX4's FlightTasks are the model (``activate(last_setpoint)``,
``applyCommandParameters``, ``update``, ``getTrajectorySetpoint``): a
:class:`FlightMode` starts from the reference in force, so no step reaches
the controller when modes change; it is given its command's parameters; it is
updated once per control period on simulated time; it gives the reference
(a :class:`~controller.trajectory.base.Trajectory`); and it says when it is
done and which mode comes next (:class:`Transition`). The
:class:`~controller.autopilot.manager.Autopilot` chooses between modes,
holds the lock, arms and disarms, and falls back when a mode cannot start.

A mode talks to the vehicle only through its :class:`ModeContext`: the
settings, the capability, the mission store, the latest state, and the event
sink. Modes never see the transport or MAVLink.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, ClassVar

import numpy as np

from controller.autopilot.inputs import Battery, Setpoint, Snapshot, Sticks, Target
from controller.autopilot.mission.capability import Capability
from controller.autopilot.flightplan import FlightPlan
from controller.autopilot.mission.validate import Mission
from controller.autopilot.settings import FlightSettings
from controller.math.mrp import to_euler
from controller.model.enums import Mode, Result, Severity
from controller.model.state import POS, REF_POS, REF_VEL, REF_YAW, REFERENCE_SIZE, SIGMA, VEL
from controller.trajectory.base import Trajectory

if TYPE_CHECKING:
    from controller.autopilot.modes.hold import Reposition
    from controller.autopilot.modes.mission import MissionStart
    from controller.autopilot.modes.orbit import OrbitRequest
    from controller.autopilot.modes.takeoff import TakeoffRequest
    from controller.autopilot.store import Store

    #: A mode's parameters: each mode has its own dataclass (TRACK: the trajectory; most modes: none).
    ModeParams = Reposition | OrbitRequest | MissionStart | TakeoffRequest | "Touchdown" | Trajectory | None

__all__ = ["FlightMode", "PlannedMode", "ModeContext", "ModeError", "Transition", "Touchdown", "MissionProgress",
           "state_reference"]


class ModeError(Exception):
    """A mode that cannot start (or take a command) now; ``result`` and ``text`` are the answer."""

    def __init__(self, result: Result, text: str) -> None:
        super().__init__(text)
        self.result = result
        self.text = text


@dataclass(frozen=True)
class Touchdown:
    """ARMED's parameters after a touchdown: when it was (s, simulated); ``COM_DISARM_LAND`` counts from then."""

    t: float


@dataclass(frozen=True)
class Transition:
    """What a finished mode asks for: the next mode, its parameters, why, and an event said after the switch."""

    mode: Mode
    params: ModeParams = None
    why: str = ""
    then: tuple[Severity, str] | None = None


@dataclass
class MissionProgress:
    """The mission the vehicle holds and how far along it is (indices into ``mission.items``)."""

    mission: Mission | None = None
    mission_id: int = 0
    current: int = -1  # item being flown (or to resume at), -1 none
    reached: int = -1  # last item reached, -1 none


@dataclass
class ModeContext:
    """What a flight mode may read and do: settings, capability, the vehicle's store, the step, the streams, events.

    ``now`` is the frozen :class:`~controller.autopilot.inputs.Snapshot` of the step (``t``, ``x``, ``on_ground``
    read through it); the streams from the ground are :class:`~controller.autopilot.inputs.Stamped` samples.
    """

    settings: FlightSettings
    capability: Capability
    store: Store
    event: Callable[[Severity, str], None]
    now: Snapshot = Snapshot()
    sticks: Sticks | None = None  # the latest MANUAL_CONTROL
    offboard: Setpoint | None = None  # the latest offboard setpoint (position .. acceleration, or attitude)
    offboard_prev: Setpoint | None = None  # the one before (to estimate a streamed path's rates)
    battery: Battery | None = None  # the latest BatteryMsg
    follow_target: Target | None = None  # the latest FOLLOW_TARGET (the target's position and velocity)
    home_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)  # the NED origin is home
    hover_thrust_n: float = 0.0  # N, the nominal model's weight (attitude setpoints' thrust scale)
    position_valid: bool = True  # the estimator's position is valid (PX4's local/global position valid)
    gravity: float = 9.81  # m/s^2, the nominal model's
    health: Any = None  # the estimator's latest EstimatorHealth (read by the failsafe), None before one

    @property
    def t(self) -> float:
        return self.now.t

    @property
    def x(self) -> np.ndarray | None:
        return self.now.x

    @property
    def on_ground(self) -> bool:
        return self.now.on_ground

    @property
    def in_air(self) -> bool:
        return self.now.x is not None and not self.now.on_ground

    @property
    def progress(self) -> MissionProgress:
        return self.store.progress

    @property
    def rally(self) -> tuple[tuple[float, float, float], ...]:
        return self.store.rally

    def sticks_fresh(self) -> bool:
        """Sticks received within ``COM_RC_LOSS_T``."""
        return self.sticks is not None and self.sticks.fresh(self.t, self.settings.manual_loss_s)


def state_reference(x: np.ndarray, moving: bool = False) -> np.ndarray:
    """A reference at the measured position and heading; with the measured velocity if ``moving``."""
    ref = np.zeros(REFERENCE_SIZE)
    ref[REF_POS] = x[POS]
    if moving:
        ref[REF_VEL] = x[VEL]
    ref[REF_YAW] = float(to_euler(np.ascontiguousarray(x[SIGMA]))[2])
    return ref


class FlightMode:
    """One flight behaviour (module docstring). Subclasses set :attr:`mode` and :attr:`flying`.

    Lifecycle: the manager builds the mode with the context, calls
    :meth:`activate` once (it may raise :class:`ModeError`, and the previous
    mode stays), then each control period samples :attr:`trajectory` at the
    simulated time, runs the control law, and calls :meth:`update`, which
    returns a :class:`Transition` when the mode is done.
    """

    mode: ClassVar[Mode]
    flying: ClassVar[bool] = True  # the control law runs (False: an idle mode, output 0 N, 0 N m)

    def __init__(self, ctx: ModeContext) -> None:
        self.ctx = ctx
        self.failsafe = ""  # why a failsafe switched to this mode ("" when the pilot or a mode did)

    @property
    def name(self) -> str:
        return self.mode.name

    def activate(self, t: float, ref: np.ndarray | None, params: ModeParams = None) -> None:
        """Start at ``t`` from the reference in force ``ref`` (18,; None on the ground or before a state)."""

    def apply(self, t: float, ref: np.ndarray | None, params: ModeParams) -> None:
        """New command parameters while active; by default the mode starts again from ``ref``."""
        self.activate(t, ref, params)

    @property
    def trajectory(self) -> Trajectory | None:
        """The reference this mode flies (None for an idle mode)."""
        return None

    #: Where the mode is taking the vehicle (NED, m), for the ground: a go-to, a return, an orbit's centre.
    target_ned: tuple[float, float, float] | None = None
    #: The orbit being flown (m, > 0 clockwise); 0 when not orbiting.
    orbit_radius: float = 0.0
    #: ``(sigma_d, omega_d_body, thrust N)`` flown straight into the law's rotational loop instead of a
    #: reference (an offboard attitude setpoint), or None.
    attitude_setpoint: tuple | None = None

    def update(self, t: float, on_ground: bool) -> Transition | None:
        """After the control step at ``t``: progress on simulated time; the next mode when done."""
        return None

    def phase(self, t: float) -> str:
        """Which part of the mode is flown at ``t`` (a return's "climb", "return", "descend", "land")."""
        return ""

    def touched_down(self, t: float) -> Transition:
        """The land detector confirmed a touchdown at ``t`` while flying this mode: idle on the ground
        (``COM_DISARM_LAND`` counts from ``t``), as PX4 ends any flight that touches down."""
        self.ctx.event(Severity.INFO, "touchdown")
        return Transition(Mode.ARMED, Touchdown(t))

    def deactivate(self) -> None:
        """The mode is left (another was switched to)."""


class PlannedMode(FlightMode):
    """A mode that flies a :class:`~controller.autopilot.flightplan.FlightPlan` and ends with it.

    A plan that does not land ends at ``t_end`` (:meth:`plan_ended`); one that
    lands ends at the touchdown the land detector confirms
    (:meth:`FlightMode.touched_down`), the vehicle then ARMED on the ground.
    """

    def __init__(self, ctx: ModeContext) -> None:
        super().__init__(ctx)
        self.plan: FlightPlan | None = None
        self._ended = False

    def fly(self, plan: FlightPlan) -> None:
        self.plan = plan
        self._ended = False

    @property
    def trajectory(self) -> Trajectory | None:
        return self.plan.trajectory if self.plan is not None else None

    def phase(self, t: float) -> str:
        name = ""
        for label, start in self.plan.phases if self.plan is not None else ():
            if start <= t:
                name = label
        return name

    def update(self, t: float, on_ground: bool) -> Transition | None:
        plan = self.plan
        step = self.progress(t)
        if step is not None:
            return step
        if not plan.lands and not self._ended and t >= plan.t_end:
            self._ended = True
            return self.plan_ended(t)
        return None

    def progress(self, t: float) -> Transition | None:
        """Items reached along the plan (missions); None to go on."""
        return None

    def plan_ended(self, t: float) -> Transition | None:
        """The motion of a plan that does not land has ended; by default the mode goes on holding there."""
        return None


def finite_or(value: float, default: float) -> float:
    """``value`` when it is a finite number, else ``default``."""
    return value if isinstance(value, (int, float)) and math.isfinite(value) else default
