"""What the autopilot tells the ground, the record and the flight log each step: the status message, the
record's row, the log's status and setpoints.

Both show one reference, chosen here once (:func:`shown_reference`): the
reference of the last step flown, or at rest (disarmed, idle on the ground,
before any step) the measured position and heading.
"""

from __future__ import annotations

import numpy as np

from controller.autopilot.modes.base import state_reference
from controller.model.enums import Mode, StatusFlag
from controller.model.state import REF_POS, REF_YAW, REFERENCE_SIZE
from controller.transport.wire import StatusMsg

__all__ = ["shown_reference", "record_row", "status_message", "status_flags", "log_status", "log_setpoint", "IDLE"]

IDLE = (Mode.DISARMED, Mode.ARMED)  # the modes that fly nothing: the reference shown is where the vehicle is
_ZERO3 = (0.0, 0.0, 0.0)


def shown_reference(mode: Mode, ref: np.ndarray | None, x: np.ndarray | None) -> np.ndarray:
    """The reference the ground and the record see (module docstring)."""
    if ref is not None and mode not in IDLE:
        return ref
    if x is not None:
        return state_reference(x)
    return np.zeros(REFERENCE_SIZE)


def _diagnostics(controller):
    try:
        return controller.diagnostics()
    except Exception:  # a controller that has not run yet
        return None


def record_row(ap) -> tuple:
    """The full-rate record's row of the last step (:data:`~controller.transport.record.CONTROL_COLUMNS`)."""
    mode = ap.active_mode.mode
    ref = shown_reference(mode, ap.last_reference, ap.ctx.x)
    d = _diagnostics(ap.controller)
    da, dr = (d.dist_accel_ned.tolist(), d.dist_rot.tolist()) if d is not None else (_ZERO3, _ZERO3)
    p = ap.ctx.progress
    r = ref[REF_POS].tolist()
    return (int(mode), 1 if mode != Mode.DISARMED else 0, p.mission_id, p.current, p.reached,
            r[0], r[1], r[2], float(ref[REF_YAW]), da[0], da[1], da[2], dr[0], dr[1], dr[2])


def status_message(ap, seq: int, t: float) -> StatusMsg:
    """What the autopilot is doing, for the ground (all fields finite)."""
    a = ap.active_mode
    ref = shown_reference(a.mode, ap.last_reference, ap.ctx.x)
    d = _diagnostics(ap.controller)
    diag = ([np.asarray(v, float) for v in (d.dist_accel_ned, d.dist_rot, d.sigma_d, d.omega_d_body)]
            if d is not None else [np.zeros(3)] * 4)
    da, dr, sigma_d, omega_d = (v if v.shape == (3,) and np.all(np.isfinite(v)) else np.zeros(3) for v in diag)
    p = ap.ctx.progress
    target = np.array(a.target_ned if a.target_ned is not None else _ZERO3, dtype=float)
    return StatusMsg(
        seq, t, ap.shown_mode, ap.armed, p.mission_id, p.current, p.reached,
        np.array(ref, dtype=float), da, dr, float(ap.thrust), np.array(ap.torque, dtype=float),
        target, float(a.orbit_radius), sigma_d, omega_d, flags=status_flags(ap), thrust_norm=ap.thrust_norm(),
    )


def status_flags(ap) -> StatusFlag:
    fs, s = ap.failsafes, ap.settings
    flags = StatusFlag(0)
    if ap.store.fenced(s):
        flags |= StatusFlag.FENCE_ENABLED
    if fs.breached is not None:
        flags |= StatusFlag.FENCE_BREACHED
    if fs.gcs_lost:
        flags |= StatusFlag.DATA_LINK_LOST
    if fs.battery.level >= 1:
        flags |= StatusFlag.BATTERY_LOW
    if fs.battery.level >= 2:
        flags |= StatusFlag.BATTERY_CRITICAL
    if ap.active_mode.failsafe:
        flags |= StatusFlag.FAILSAFE
    if ap.land.landed:
        flags |= StatusFlag.LANDED
    return flags | fs.estimate_flags()


def log_status(ap) -> tuple[Mode, bool, bool, int]:
    """(mode in force, armed, flying a failsafe's action, :class:`StatusFlag` bits), for the flight log's
    vehicle_status."""
    a = ap.active_mode
    return a.mode, a.mode != Mode.DISARMED, bool(a.failsafe), int(status_flags(ap))


def log_setpoint(ap) -> tuple:
    """The setpoints of the last step, for the flight log's setpoint topics.

    ``(reference, sigma_d, omega_d_body, dist_accel_ned, dist_rot, thrust_norm, torque_norm)``:
    the reference flown (18 floats, :mod:`controller.model.state`; None when the law did not run:
    idle on the ground), the law's desired attitude (MRP) and rate (rad/s), the ESO estimates
    (m/s^2 NED, rad/s^2 body), the thrust command as PX4 normalises it (``Autopilot.thrust_norm``) and
    the torque command over the airframe's largest torque (``VehicleModel.torque_max``, per axis;
    not clipped, so a saturating command shows above 1).
    """
    ref = ap.last_reference
    ref = ref.tolist() if ref is not None and ap.active_mode.flying else None
    try:
        da, dr, sd, wd = ap.controller.log_diagnostics()
        diag = (sd, wd, da, dr)
    except Exception:  # a controller that has not run yet
        diag = ([0.0] * 3,) * 4
    tmax = ap.nominal.torque_max
    tau = [float(v) / tmax for v in np.asarray(ap.torque, dtype=float).tolist()]
    return (ref, *diag, ap.thrust_norm(), tau)
