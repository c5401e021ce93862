"""What a flight leaves behind: the full-rate record, its figures and digest, the plots.

The simulator records the true state and applied command of every control
period (``python -m sitl --record``), the controller the mode, reference and
ESO estimates of every step (``python -m controller --record``):
:func:`join_records` joins them by step number into the flight's full-rate
record (:data:`RECORD_COLUMNS`, written by :func:`write_record` as Parquet or
CSV); :func:`record_digest` is the sha256 of its canonical bytes (each column's
name, then its values as little-endian int64 or float64, in
:data:`RECORD_COLUMNS` order), so two flights compare with one string whatever
the file format. Every figure comes from the record, never from streams
decimated by the wall clock: :func:`flight_table` adds the tracking error
and Euler angles (:data:`FLIGHT_COLUMNS`), :func:`tracking_error` is the
position minus the reference while the mission is flown off the ground,
:func:`error_summary` its RMS per axis and largest norm, :func:`flight_figures`
everything ``vtol-sitl fly`` reports; :func:`write_flight_plots` writes ``path.png``,
``errors.png`` and ``eso.png``. :func:`record_log_figures` gives from the record what
``vtol-sitl log`` gives from a flight log (:class:`LogFigures`: the duration,
the modes flown as PX4's navigation states with their times, the tracking
error), so the two can be compared.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from controller.transport.record import CONTROL_COLUMNS, CONTROL_INTS, RecordError, read_record, write_columns

__all__ = ["ReportError", "RECORD_COLUMNS", "RECORD_INTS", "FLIGHT_COLUMNS", "AIRBORNE_M", "join_records",
           "read_flight_record", "write_record", "record_digest", "flight_table", "tracking_error",
           "error_summary", "Figures", "flight_figures", "write_flight_plots", "LogFigures", "record_log_figures",
           "mode_segments", "rms_of"]

AIRBORNE_M = 0.01  # m above the ground plane (at home, down = 0): counted as flying

_STATE_NAMES = ([f"pos_{a}" for a in "ned"] + [f"vel_{a}" for a in "ned"] + [f"sigma_{i}" for i in (1, 2, 3)]
                + [f"omega_{a}" for a in "xyz"] + ["thrust"] + [f"torque_{a}" for a in "xyz"])

#: The flight's full-rate record: one row per control period. The true state (``pos_*`` m NED,
#: ``vel_*`` m/s NED, ``sigma_*`` MRP body FRD -> NED, ``omega_*`` rad/s body, the actuators'
#: ``thrust`` N and ``torque_*`` N m body), the command applied (``thrust_d`` N, ``torque_d_*`` N m),
#: and the controller's side (:data:`controller.transport.record.CONTROL_COLUMNS`).
RECORD_COLUMNS = (["seq", "t"] + _STATE_NAMES + ["thrust_d", "torque_d_x", "torque_d_y", "torque_d_z"]
                  + CONTROL_COLUMNS[2:])
RECORD_INTS = frozenset(CONTROL_INTS)

FLIGHT_COLUMNS = (
    ["seq", "t", "mode", "armed", "mission_current", "mission_reached"]
    + [f"pos_{a}" for a in "ned"] + [f"vel_{a}" for a in "ned"]
    + [f"ref_{a}" for a in "ned"] + [f"err_{a}" for a in "ned"]
    + ["roll", "pitch", "yaw", "yaw_ref", "thrust_d"]
    + [f"eso_acc_{a}" for a in "ned"] + [f"eso_rot_{a}" for a in "xyz"]
)


class ReportError(RuntimeError):
    """The flight left nothing to report on (one line for the user)."""


def join_records(sim: dict[str, np.ndarray], control: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The full-rate record (:data:`RECORD_COLUMNS`): the steps both processes recorded, by step number.

    ``sim``: the simulator's record (``seq, t, x0..x15, thrust_d, torque_d_*``);
    ``control``: the controller's (:data:`controller.transport.record.CONTROL_COLUMNS`).
    A step whose times differ (it should not happen) is left out.
    """
    if len(sim.get("seq", ())) == 0:
        raise ReportError("the simulator's record is empty")
    if len(control.get("seq", ())) == 0:
        raise ReportError("the controller's record is empty")
    s_seq = np.asarray(sim["seq"], dtype=np.int64)
    c_seq = np.asarray(control["seq"], dtype=np.int64)
    # the last row of a step wins (a restarted controller may have answered a step again)
    c_last = {int(q): i for i, q in enumerate(c_seq)}
    si, ci = [], []
    for i, q in enumerate(s_seq):
        j = c_last.get(int(q))
        if j is not None and sim["t"][i] == control["t"][j]:
            si.append(i)
            ci.append(j)
    if not si:
        raise ReportError("no step of the controller's record matches the simulator's")
    si, ci = np.array(si), np.array(ci)
    out: dict[str, np.ndarray] = {"seq": s_seq[si], "t": np.asarray(sim["t"], float)[si]}
    for k, name in enumerate(_STATE_NAMES):
        out[name] = np.asarray(sim[f"x{k}"], float)[si]
    for name in ("thrust_d", "torque_d_x", "torque_d_y", "torque_d_z"):
        out[name] = np.asarray(sim[name], float)[si]
    for name in CONTROL_COLUMNS[2:]:
        out[name] = np.asarray(control[name], np.int64 if name in CONTROL_INTS else float)[ci]
    return {name: out[name] for name in RECORD_COLUMNS}


def read_flight_record(sim_path: Path, control_path: Path) -> dict[str, np.ndarray]:
    """:func:`join_records` of the two processes' records on disk (whole or, mid-run, their parts)."""
    try:
        return join_records(read_record(sim_path), read_record(control_path))
    except RecordError as exc:
        raise ReportError(str(exc)) from None


def write_record(record: dict[str, np.ndarray], path: Path) -> Path:
    """The full-rate record to ``path``: Parquet, or CSV for a ``.csv`` path."""
    return write_columns(record, path, RECORD_COLUMNS, RECORD_INTS)


def record_digest(record: dict[str, np.ndarray]) -> str:
    """``sha256:<hex>`` of the record's canonical bytes (module docstring): equal flights, equal digests."""
    h = hashlib.sha256()
    for name in RECORD_COLUMNS:
        h.update(name.encode() + b"\0")
        dtype = "<i8" if name in RECORD_INTS else "<f8"
        h.update(np.ascontiguousarray(np.asarray(record[name]).astype(dtype)).tobytes())
    return "sha256:" + h.hexdigest()


def flight_table(record: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """:data:`FLIGHT_COLUMNS` of a record: the tracking error and the Euler angles added."""
    from controller.math import mrp

    table = {name: record[name] for name in FLIGHT_COLUMNS if name in record}
    for a in "ned":
        table[f"err_{a}"] = record[f"pos_{a}"] - record[f"ref_{a}"]
    sig = np.column_stack([record["sigma_1"], record["sigma_2"], record["sigma_3"]])
    eul = np.array([mrp.to_euler(np.ascontiguousarray(s)) for s in sig]) if len(sig) else np.empty((0, 3))
    table["roll"], table["pitch"], table["yaw"] = eul[:, 0], eul[:, 1], eul[:, 2]
    return {name: table[name] for name in FLIGHT_COLUMNS}


def tracking_error(table: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) position error, and the mask of the samples flown in mode MISSION off the ground.

    On the ground the reference may lead the vehicle (a takeoff ramping up,
    a landing descending until the touchdown is confirmed) with nothing to
    track it: those samples are not tracking error.
    """
    from controller.model.enums import Mode

    err = np.column_stack([table["pos_n"] - table["ref_n"], table["pos_e"] - table["ref_e"],
                           table["pos_d"] - table["ref_d"]])
    airborne = table["pos_d"] < -AIRBORNE_M
    mask = (table["mode"] == int(Mode.MISSION)) & (table["armed"] > 0) & airborne
    return err, mask


def error_summary(table: dict[str, np.ndarray]) -> tuple[list[float], float, int]:
    """(RMS per axis north, east, down in m, largest error norm in m, samples) of :func:`tracking_error`."""
    err, mask = tracking_error(table)
    if not mask.any():
        return [math.nan] * 3, math.nan, 0
    rms = np.sqrt(np.mean(err[mask] ** 2, axis=0))
    return [float(v) for v in rms], float(np.max(np.linalg.norm(err[mask], axis=1))), int(mask.sum())


@dataclass(frozen=True)
class Figures:
    """What a flight's record says (all of it a function of the mission, the options and the seed)."""

    items_reached: int  # mission items reached (the controller's last reached index + 1, of the last mission)
    landed: bool  # every item reached, airborne at some point, on the ground at the end
    rms_m: list[float]  # RMS tracking error north, east, down (m) over the samples flown in MISSION
    max_error_m: float  # largest tracking error norm (m)
    samples: int  # control periods in the RMS
    sim_s: float  # simulated s from the mission start (the first step in MISSION) to the end of the flight
    steps: int  # rows of the record
    digest: str  # record_digest


def flight_figures(record: dict[str, np.ndarray], n_items: int) -> Figures:
    """:class:`Figures` of a mission of ``n_items`` items flown as ``record`` says.

    The end of the flight: the first step after the mission start where the
    vehicle is disarmed, else the last step of the record.
    """
    from controller.model.enums import Mode

    mode, armed, t = record["mode"], record["armed"], record["t"]
    started = np.flatnonzero(mode == int(Mode.MISSION))
    if started.size:
        i0 = int(started[0])
        after = np.flatnonzero(armed[i0:] == 0)
        i1 = i0 + int(after[0]) if after.size else len(t) - 1
        sim_s = float(t[i1] - t[i0])
        mid = record["mission_id"][i0]
        ours = record["mission_id"] == mid
        reached = int(record["mission_reached"][ours].max()) + 1 if ours.any() else 0
    else:
        sim_s, reached = 0.0, 0
    rms, max_err, samples = error_summary(record)
    airborne = record["pos_d"] < -AIRBORNE_M
    landed = bool(reached >= n_items and airborne.any() and not airborne[-1])
    return Figures(items_reached=min(reached, n_items), landed=landed, rms_m=rms, max_error_m=max_err,
                   samples=samples, sim_s=sim_s, steps=int(len(t)), digest=record_digest(record))


@dataclass(frozen=True)
class LogFigures:
    """What ``vtol-sitl log`` reports of a flight log (and :func:`record_log_figures` of a record)."""

    start_s: float  # simulated s of the first sample
    duration_s: float  # from the first sample to the last
    modes: list[tuple[str, float, float]]  # (PX4 navigation state, from, to), simulated s
    rms_m: list[float]  # RMS of the true position minus the setpoint, north, east, down, m (in AUTO_MISSION, airborne)
    max_error_m: float
    samples: int
    failsafes: list[tuple[float, str, str]] | None = None  # (s, the mode it switched to, what was said); None: unknown

    def as_dict(self) -> dict:
        return {"start_s": self.start_s, "duration_s": self.duration_s,
                "modes": [list(m) for m in self.modes], "rms_m": self.rms_m, "max_error_m": self.max_error_m,
                "samples": self.samples, "failsafes": None if self.failsafes is None else [list(f) for f in self.failsafes]}


def mode_segments(t: np.ndarray, nav: np.ndarray, t_end: float) -> list[tuple[str, float, float]]:
    """(navigation state name, from, to) of each run of equal ``nav`` (PX4's numbers) starting at ``t``."""
    from controller.flightlog.px4 import NAV_STATE_NAMES

    out = []
    if len(t) == 0:
        return out
    change = np.flatnonzero(np.diff(nav) != 0) + 1
    starts = np.r_[0, change]
    for k, i in enumerate(starts):
        end = float(t[starts[k + 1]]) if k + 1 < len(starts) else float(t_end)
        out.append((NAV_STATE_NAMES.get(int(nav[i]), str(int(nav[i]))), float(t[i]), end))
    return out


def rms_of(err: np.ndarray) -> tuple[list[float], float, int]:
    """(RMS per axis, largest norm, samples) of (N, 3) errors; NaN when there are none."""
    if len(err) == 0:
        return [math.nan] * 3, math.nan, 0
    err = np.asarray(err, dtype=np.float64)
    rms = np.sqrt(np.mean(err ** 2, axis=0))
    return [float(v) for v in rms], float(np.max(np.linalg.norm(err, axis=1))), int(len(err))


def record_log_figures(record: dict[str, np.ndarray], times_s: np.ndarray | None = None,
                float32: bool = False) -> LogFigures:
    """:class:`LogFigures` of the full-rate record: the modes as PX4's navigation states
    (:data:`controller.flightlog.px4.NAV_STATE`), the tracking error as :func:`tracking_error` has it.

    ``times_s``: only the rows at these simulated times count in the error (a log's samples);
    ``float32``: positions and references rounded to float32 first (as a log stores them).
    Failsafes are not in the record (None).
    """
    from controller.flightlog.px4 import NAV_STATE

    t = np.asarray(record["t"], dtype=np.float64)
    nav = np.array([NAV_STATE[int(m)] for m in record["mode"]], dtype=np.int64)
    pos = np.column_stack([record[f"pos_{a}"] for a in "ned"])
    ref = np.column_stack([record[f"ref_{a}"] for a in "ned"])
    if float32:
        pos, ref = pos.astype(np.float32).astype(np.float64), ref.astype(np.float32).astype(np.float64)
    from controller.model.enums import Mode

    mask = (np.asarray(record["mode"]) == int(Mode.MISSION)) & (np.asarray(record["armed"]) > 0) \
        & (pos[:, 2] < -AIRBORNE_M)
    if times_s is not None:
        us = np.round(t * 1e6).astype(np.int64)
        mask &= np.isin(us, np.round(np.asarray(times_s) * 1e6).astype(np.int64))
    rms, mx, n = rms_of(pos[mask] - ref[mask])
    t_end = float(t[-1]) if len(t) else 0.0
    return LogFigures(start_s=float(t[0]) if len(t) else 0.0, duration_s=t_end - (float(t[0]) if len(t) else 0.0),
                      modes=mode_segments(t, nav, t_end), rms_m=rms, max_error_m=mx, samples=n)


def write_flight_plots(table: dict[str, np.ndarray], mask: np.ndarray, mission, out: Path,
                name: str = "mission") -> list[Path]:
    """path.png (3-D path and reference), errors.png (per axis), eso.png (ESO estimates)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from link.mission.item import GLOBAL_FRAMES

    t = table["t"]
    written = []
    # 3-D path: north, east, altitude (up), actual and reference, mission waypoints.
    fig = plt.figure(figsize=(8, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(table["ref_n"], table["ref_e"], -table["ref_d"], "--", color="tab:orange", lw=1.2, label="reference")
    ax.plot(table["pos_n"], table["pos_e"], -table["pos_d"], color="tab:blue", lw=1.0, label="flown")
    wps = [mission.home.to_ned(it.lat, it.lon, mission.home.alt) + (it.alt,)
           for it in mission.items if it.frame in GLOBAL_FRAMES]
    if wps:
        w = np.array(wps)
        ax.scatter(w[:, 0], w[:, 1], w[:, 3], s=8, color="k", label="waypoints")
    span = [np.ptp(np.r_[table["pos_n"], table["ref_n"]]), np.ptp(np.r_[table["pos_e"], table["ref_e"]]),
            np.ptp(np.r_[table["pos_d"], table["ref_d"]])]
    ax.set_box_aspect([max(v, 1.0) for v in span])  # metres look like metres on every axis
    ax.set_xlabel("north (m)")
    ax.set_ylabel("east (m)")
    ax.set_zlabel("altitude (m)")
    ax.set_title(f"{name}: flown vs reference")
    ax.legend(loc="upper left")
    fig.tight_layout()
    written.append(out / "path.png")
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)
    # Errors per axis.
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for ax, a in zip(axes, "ned"):
        e = table[f"err_{a}"]
        ax.plot(t, np.where(mask, e, np.nan), lw=0.8)
        rms = float(np.sqrt(np.mean(e[mask] ** 2))) if mask.any() else math.nan
        ax.set_ylabel(f"{a} error (m)")
        ax.set_title(f"{'north east down'.split()['ned'.index(a)]}: RMS {rms:.4f} m", fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("simulated time (s)")
    fig.tight_layout()
    written.append(out / "errors.png")
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)
    # ESO estimates.
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for a in "ned":
        axes[0].plot(t, table[f"eso_acc_{a}"], lw=0.8, label=a)
    axes[0].set_ylabel("translational (m/s^2)")
    axes[0].set_title("ESO estimates of the compound disturbances", fontsize=9)
    for a in "xyz":
        axes[1].plot(t, table[f"eso_rot_{a}"], lw=0.8, label=a)
    axes[1].set_ylabel("rotational (rad/s^2)")
    axes[1].set_xlabel("simulated time (s)")
    for ax in axes:
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    written.append(out / "eso.png")
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)
    return written
