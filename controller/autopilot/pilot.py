"""The smallest pilot: one control law on one trajectory, no modes, no commands.

The node (:mod:`controller.transport.node`) drives a
:class:`~controller.transport.node.Pilot`: the
:class:`~controller.autopilot.manager.Autopilot` (modes, missions,
parameters), or this :class:`TrackPilot`.
"""

from __future__ import annotations

import math

import numpy as np

from controller.autopilot.settings import FlightSettings
from controller.model.enums import Mode, Result
from controller.transport.wire import EventMsg, ParamReply, Reply, StatusMsg

__all__ = ["TrackPilot"]


class TrackPilot:
    """The smallest pilot: one controller flying one trajectory (Mode.TRACK), no commands.

    ``step`` is exactly ``controller.update(t, x, trajectory.sample(t))`` (the sample
    taken ahead by ``prepare`` when its time matches), as in
    :func:`sitl.runtime.inprocess.fly_in_process`. Used where the
    :class:`~controller.autopilot.manager.Autopilot` is not wanted (benchmarks, the
    lockstep's own tests).
    """

    thread_safe = False
    log_version = 0  # its status never changes (TRACK, armed)

    def __init__(self, controller, trajectory) -> None:
        self.events: list[EventMsg] = []  # never any
        self.controller = controller
        self.trajectory = trajectory
        self._next = (math.nan, None)  # (t, reference) sampled ahead by prepare()
        self._T = 0.0
        self._tau = np.zeros(3)
        self._ref = None  # the reference of the last step

    def reset(self, t: float, x: np.ndarray) -> None:
        self.controller.reset(t, x)

    def prepare(self, t: float) -> None:
        self._next = (t, self.trajectory.sample(t))

    def step(self, seq: int, t: float, x: np.ndarray, on_ground: bool):
        nt, ref = self._next
        ref = ref if nt == t else self.trajectory.sample(t)
        T, tau = self.controller.update(t, np.array(x), ref)
        self._T, self._tau, self._ref = T, tau, ref
        return T, tau

    def handle_command(self, req) -> Reply:
        return Reply(Result.UNSUPPORTED, "this controller only tracks its trajectory")

    def handle_mission(self, req) -> Reply:
        return Reply(Result.UNSUPPORTED, "this controller only tracks its trajectory")

    def handle_param(self, req) -> ParamReply:
        return ParamReply(Result.UNSUPPORTED, (), "no parameters")

    def handle_rally(self, req) -> Reply:
        return Reply(Result.UNSUPPORTED, "this controller only tracks its trajectory")

    def handle_fence(self, req) -> Reply:
        return Reply(Result.UNSUPPORTED, "this controller only tracks its trajectory")

    def handle_setpoint(self, msg) -> None:
        pass  # no modes to steer

    def handle_battery(self, msg) -> None:
        pass  # no failsafes

    def drain_events(self) -> list[EventMsg]:
        return []

    def record_row(self, seq: int, t: float) -> tuple:
        """The full-rate record's row of this step (:data:`~controller.transport.record.CONTROL_COLUMNS`)."""
        from controller.transport.record import status_row

        return status_row(self.status(seq, t))

    def log_status(self) -> tuple[Mode, bool, bool, int]:
        """As :meth:`controller.autopilot.manager.Autopilot.log_status`: TRACK, armed, no failsafe, no flags."""
        return Mode.TRACK, True, False, 0

    def log_setpoint(self) -> tuple:
        """As :meth:`controller.autopilot.manager.Autopilot.log_setpoint` (``MPC_THR_HOVER`` at its default)."""
        d = self.controller.diagnostics()
        m = self.controller.nominal
        ref = None if self._ref is None else np.asarray(self._ref, dtype=float).tolist()
        tau = [float(v) / m.torque_max for v in np.asarray(self._tau, dtype=float).tolist()]
        return (ref, d.sigma_d.tolist(), d.omega_d_body.tolist(), d.dist_accel_ned.tolist(), d.dist_rot.tolist(),
                min(max(float(self._T) / m.hover_thrust * FlightSettings.hover_thrust, 0.0), 1.0), tau)

    def param_types(self) -> dict[str, bool]:
        return {}

    def status(self, seq: int, t: float) -> StatusMsg:
        d = self.controller.diagnostics()
        return StatusMsg(
            seq=int(seq or 0), t=float(t), mode=Mode.TRACK, armed=True, mission_id=0,
            mission_current=-1, mission_reached=-1, reference=self.trajectory.sample(t),
            dist_accel_ned=d.dist_accel_ned, dist_rot=d.dist_rot, thrust_d=float(self._T),
            torque_d_body=np.asarray(self._tau, dtype=float),
        )
