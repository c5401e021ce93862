"""The numbers of one flight and its pass/fail, from its time series.

Definitions (``e = xi - xi_d``, the position error, m; ``t`` the control times):

- ``rms_x, rms_y, rms_z``: RMS of each axis of ``e`` over the whole run;
- ``rms_w_x, rms_w_y, rms_w_z``: the same over ``t >= t0 + rms_window_start``
  (after the transient; 10 s for the paper scenario), and ``rms_w`` their norm,
  the RMS of ``|e|`` over that window: the campaign's one-number error;
- ``max_err``: max ``|e|`` over the whole run, ``max_err_w`` over the window;
- ``settle_time``: the first ``t`` (s, from t0) after which ``|e| <= settle_tol``
  for every later sample of the flight; NaN when ``|e|`` is above it at the end;
- ``max_tilt_deg``: max angle between the body z axis and the vertical;
- ``ground_strike_t``: first time the down position reaches ``criteria.ground_ned``
  (NaN: never, or no ground);
- ``thrust_rate_rms_w`` (N/s), ``torque_rate_rms_w`` (N m/s, of ``|tau|``'s
  vector rate): RMS over the window of the rate of the thrust and torque the
  actuators deliver (the plant state's actuator outputs, first differences
  over the control period): the actuator noise the gains pass (sensor noise
  through the estimator and the law). NaN without the actuator series.

A flight passes when its state and error stayed finite, no bound of the criteria is
exceeded and it did not strike the ground; ``reason`` lists every failure
(``""`` when it passed).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["METRICS", "flight_metrics", "failed_metrics"]

METRICS = ("rms_x", "rms_y", "rms_z", "rms_w_x", "rms_w_y", "rms_w_z", "rms_w", "max_err", "max_err_w",
           "settle_time", "max_tilt_deg", "ground_strike_t", "t_end", "thrust_rate_rms_w", "torque_rate_rms_w")


def _tilt_deg(sigma: np.ndarray) -> np.ndarray:
    """Angle of ``R e3`` from ``e3``: ``cos = C33 = 1 - 8 (s1^2 + s2^2) / (1 + |s|^2)^2``."""
    s2 = np.sum(sigma * sigma, axis=1)
    c33 = 1.0 - 8.0 * (sigma[:, 0] ** 2 + sigma[:, 1] ** 2) / (1.0 + s2) ** 2
    return np.degrees(np.arccos(np.clip(c33, -1.0, 1.0)))


def failed_metrics(reason: str, t_end: float = math.nan) -> dict:
    """The row of a flight that produced no usable series (diverged or crashed)."""
    row = {k: math.nan for k in METRICS}
    row.update(t_end=t_end, finite=False, passed=False, reason=reason)
    return row


def _rate_rms(t: np.ndarray, y: np.ndarray) -> float:
    """RMS of the first-difference rate of ``y`` (N, k) over ``t`` (N,): of its norm for k > 1."""
    if t.size < 2:
        return math.nan
    r = np.diff(y, axis=0) / np.diff(t)[:, None]
    return float(np.sqrt(np.mean(np.sum(r * r, axis=1))))


def flight_metrics(t: np.ndarray, pos: np.ndarray, ref_pos: np.ndarray, sigma: np.ndarray, t0: float,
                   window_start: float, criteria, actuators: np.ndarray | None = None) -> dict:
    """Metrics and pass/fail of a flight: ``t`` (N,), ``pos``, ``ref_pos``, ``sigma`` (N, 3); ``actuators``
    (N, 4): thrust (N) and torque (N m, body) delivered, the plant state's last four columns."""
    finite = bool(np.all(np.isfinite(pos)) and np.all(np.isfinite(sigma)))
    if not finite:
        bad = int(np.argmin(np.all(np.isfinite(pos), axis=1) & np.all(np.isfinite(sigma), axis=1)))
        return failed_metrics(f"diverged: non-finite state at t={t[bad] - t0:.3f} s", float(t[-1] - t0))
    win = t >= t0 + window_start - 1e-9
    with np.errstate(over="ignore", invalid="ignore"):  # a flight far away overflows to inf: a failure below
        e = pos - ref_pos
        en = np.linalg.norm(e, axis=1)
        rms = np.sqrt(np.mean(e * e, axis=0))
        rms_w = np.sqrt(np.mean(e[win] * e[win], axis=0)) if np.any(win) else np.full(3, math.nan)
    tol = criteria.settle_tol
    above = np.flatnonzero(en > tol)
    if above.size == 0:
        settle = 0.0
    elif above[-1] == en.size - 1:
        settle = math.nan
    else:
        settle = float(t[above[-1] + 1] - t0)
    tilt = float(np.max(_tilt_deg(sigma)))
    strike = math.nan
    if criteria.ground_ned is not None:
        hit = np.flatnonzero(pos[:, 2] >= criteria.ground_ned - 1e-9)
        if hit.size:
            strike = float(t[hit[0]] - t0)
    row = {
        "rms_x": float(rms[0]), "rms_y": float(rms[1]), "rms_z": float(rms[2]),
        "rms_w_x": float(rms_w[0]), "rms_w_y": float(rms_w[1]), "rms_w_z": float(rms_w[2]),
        "rms_w": float(np.sqrt(np.sum(rms_w * rms_w))) if np.all(np.isfinite(rms_w)) else math.inf,
        "max_err": float(np.max(en)), "max_err_w": float(np.max(en[win])) if np.any(win) else math.nan,
        "settle_time": settle, "max_tilt_deg": tilt, "ground_strike_t": strike, "t_end": float(t[-1] - t0),
        "thrust_rate_rms_w": math.nan, "torque_rate_rms_w": math.nan,
    }
    if actuators is not None and np.all(np.isfinite(actuators)):
        row["thrust_rate_rms_w"] = _rate_rms(t[win], actuators[win, 0:1])
        row["torque_rate_rms_w"] = _rate_rms(t[win], actuators[win, 1:4])
    why = []
    if not (math.isfinite(row["rms_w"]) and math.isfinite(row["max_err"])):
        why.append("diverged: error not finite")
    if criteria.rms_max is not None and not row["rms_w"] <= criteria.rms_max:
        why.append(f"rms {row['rms_w']:.3g} m > {criteria.rms_max:g} m")
    if criteria.max_error_max is not None and not row["max_err_w"] <= criteria.max_error_max:
        why.append(f"max error {row['max_err_w']:.3g} m > {criteria.max_error_max:g} m")
    if criteria.tilt_max_deg is not None and not tilt <= criteria.tilt_max_deg:
        why.append(f"tilt {tilt:.3g} deg > {criteria.tilt_max_deg:g} deg")
    if math.isfinite(strike):
        why.append(f"ground strike at t={strike:.3f} s")
    row.update(finite=True, passed=not why, reason="; ".join(why))
    return row
