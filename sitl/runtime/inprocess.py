"""Fly a controller against the plant in one process, no transport (the reference run).

Each control period ``k`` (``control_dt``, zero-order hold)::

    thrust, torque = controller.update(t_k, x_k, trajectory.sample(t_k))
    plant.step(thrust, torque, n=round(control_dt / plant.dt))

after ``controller.reset(t_0, x_0)``, the same first call a controller process
makes on its first state message, so the lockstep run can equal this one bit
for bit. Everything is logged into preallocated arrays at ``t_k`` (before the
step): the true state, the reference, the command it returned and its
diagnostics.

With an ``estimator`` (and a :class:`sitl.physics.world.World` carrying
sensors as the plant) the controller flies on
``estimator.update(t_k, x_k, world.measurements, landed=on_ground)`` instead of the true
state, as a controller process with ``--estimator ekf`` does; the log also
holds the estimates and the true disturbance (with the wind's drag).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from controller.model.state import REFERENCE_SIZE, STATE_SIZE

__all__ = ["FlightLog", "fly_in_process", "fly_pilot"]


@dataclass
class FlightLog:
    """Time series of one flight, one row per control period."""

    t: np.ndarray  # (N,) s
    x: np.ndarray  # (N, 16) plant state at t (controller.transport.wire layout)
    ref: np.ndarray  # (N, 18) reference at t (controller.transport.wire REF_* layout)
    thrust_d: np.ndarray  # (N,) commanded thrust, N
    torque_d: np.ndarray  # (N, 3) commanded torque, body, N m
    dist_accel_ned: np.ndarray  # (N, 3) controller's estimate of the translational compound disturbance, m/s^2
    dist_rot: np.ndarray  # (N, 3) controller's estimate of the rotational compound disturbance, rad/s^2
    sigma_d: np.ndarray  # (N, 3) desired attitude, MRP
    omega_d: np.ndarray  # (N, 3) desired angular rate, body, rad/s
    wall_time: float = 0.0  # s, wall-clock time the flight took
    meta: dict = field(default_factory=dict)
    x_est: np.ndarray | None = None  # (N, 16) what the controller flew on, when it flew on an estimator
    dist_true: np.ndarray | None = None  # (N, 6) the true d1 (N, NED) and d2 (N m, body), with a World

    @property
    def pos_error(self) -> np.ndarray:
        """``xi - xi_d`` (N, 3), m."""
        return self.x[:, 0:3] - self.ref[:, 0:3]

    def rms(self, t_from: float = 0.0) -> np.ndarray:
        """RMS position error per axis (m) over the samples with ``t >= t_from``."""
        sel = self.t >= t_from - 1e-12
        if not np.any(sel):
            raise ValueError(f"no samples at t >= {t_from}")
        e = self.pos_error[sel]
        return np.sqrt(np.mean(e * e, axis=0))

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        span = (self.t[-1] - self.t[0]) + (self.t[1] - self.t[0] if self.t.size > 1 else 0.0)
        return span / self.wall_time if self.wall_time > 0 else float("inf")


def fly_in_process(plant, controller, trajectory, duration: float, control_dt: float = 0.002, estimator=None) -> FlightLog:
    """Fly ``controller`` on ``plant`` along ``trajectory`` for ``duration`` s.

    Parameters
    ----------
    plant : sitl.physics.plant.Plant
        Starts from its current state and time.
    controller : controller.laws.base.Controller
        Reset from the plant's state first.
    trajectory : controller.trajectory.Trajectory
        Sampled at each control time ``t_k`` (absolute plant time).
    duration : float
        Seconds to fly; ``round(duration / control_dt)`` control periods.
    control_dt : float
        Control period, s; a whole multiple of ``plant.dt``.
    estimator : controller.estimation.base.Estimator, optional
        What the controller flies on (reset from the plant's state first); None: the true state.
    """
    n_sub = round(control_dt / plant.dt)
    if n_sub < 1 or abs(n_sub * plant.dt - control_dt) > 1e-9 * control_dt:
        raise ValueError(f"control_dt {control_dt} is not a multiple of plant.dt {plant.dt}")
    N = int(round(duration / control_dt))
    t = np.empty(N)
    xs = np.empty((N, STATE_SIZE))
    refs = np.empty((N, REFERENCE_SIZE))
    thrust_d = np.empty(N)
    torque_d = np.empty((N, 3))
    dist_a = np.empty((N, 3))
    dist_r = np.empty((N, 3))
    sig_d = np.empty((N, 3))
    om_d = np.empty((N, 3))

    sample = trajectory.sample
    update = controller.update
    diagnostics = controller.diagnostics
    step = plant.step
    controller.reset(plant.t, plant.x)
    xe = np.empty((N, STATE_SIZE)) if estimator is not None else None
    dist = np.empty((N, 6)) if hasattr(plant, "disturbance_now") else None
    if estimator is not None:
        estimator.reset(plant.t, plant.x)
    wall0 = time.perf_counter()
    for k in range(N):
        tk = plant.t
        xk = plant.x
        rk = sample(tk)
        if xe is not None:
            xe[k] = estimator.update(tk, xk, plant.measurements, landed=plant.on_ground)
            T, tq = update(tk, xe[k], rk)
        else:
            T, tq = update(tk, xk, rk)
        if dist is not None:
            dist[k] = plant.disturbance_now
        step(T, tq, n_sub)
        d = diagnostics()
        t[k] = tk
        xs[k] = xk
        refs[k] = rk
        thrust_d[k] = T
        torque_d[k] = tq
        dist_a[k] = d.dist_accel_ned
        dist_r[k] = d.dist_rot
        sig_d[k] = d.sigma_d
        om_d[k] = d.omega_d_body
    wall = time.perf_counter() - wall0
    return FlightLog(
        t=t, x=xs, ref=refs, thrust_d=thrust_d, torque_d=torque_d,
        dist_accel_ned=dist_a, dist_rot=dist_r, sigma_d=sig_d, omega_d=om_d, wall_time=wall,
        meta={"controller": type(controller).__name__, "control_dt": control_dt, "plant_dt": plant.dt},
        x_est=xe, dist_true=dist,
    )


def fly_pilot(plant, pilot, duration: float, *, control_dt: float = 0.002, seq: int = 0, observe=None,
              after=None) -> tuple[int, bool]:
    """Fly ``pilot`` (the autopilot, or any :class:`controller.transport.node.Pilot`) on ``plant`` for
    ``duration`` s in one loop, as the lockstep runs them: state ``k`` -> command ``k`` -> integrate.

    Parameters
    ----------
    plant : sitl.physics.plant.Plant
        Starts from its current state and time.
    pilot
        ``pilot.step(seq, t, x, on_ground) -> (thrust N, torque_body N m)`` each control period.
    duration : float
        s; ``round(duration / control_dt)`` control periods at most.
    control_dt : float
        Control period, s; a whole multiple of ``plant.dt``.
    seq : int
        The step number of the first state.
    observe : callable, optional
        ``observe(seq, thrust, torque)`` after the pilot's step, before the plant integrates it.
    after : callable, optional
        ``after(seq) -> bool`` once the period is integrated; True stops the flight there.

    Returns
    -------
    (int, bool)
        The step number of the next state, and whether ``after`` stopped the flight.
    """
    n_sub = round(control_dt / plant.dt)
    if n_sub < 1 or abs(n_sub * plant.dt - control_dt) > 1e-9 * control_dt:
        raise ValueError(f"control_dt {control_dt} is not a multiple of plant.dt {plant.dt}")
    for _ in range(int(round(duration / control_dt))):
        thrust, torque = pilot.step(seq, plant.t, plant.x, plant.on_ground)
        if observe is not None:
            observe(seq, thrust, torque)
        seq += 1
        plant.step(thrust, torque, n_sub)
        if after is not None and after(seq):
            return seq, True
    return seq, False

