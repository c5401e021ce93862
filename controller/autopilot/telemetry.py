"""What the autopilot tells the ground and the record each step: the status message and the record's row.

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

__all__ = ["shown_reference", "record_row", "status_message", "status_flags", "IDLE"]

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
    return flags
