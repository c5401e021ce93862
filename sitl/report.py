"""What a flight of ``vtol-sitl fly`` leaves behind: the joined table, the tracking error, the CSV and the plots.

The simulator records the true state of every control period (``--record``,
one row per step); the controller's StatusMsg of each step, heard over zenoh,
carries the reference it tracked and its ESO estimates. :func:`join_flight`
joins them by step number into one table (:data:`FLIGHT_COLUMNS`);
:func:`tracking_error` is the position minus the reference while the mission
is flown off the ground; :func:`error_summary` its RMS per axis and largest
norm; :func:`write_flight_csv` and :func:`write_plots` write ``flight.csv``,
``path.png``, ``errors.png`` and ``eso.png``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["ReportError", "FLIGHT_COLUMNS", "AIRBORNE_M", "join_flight", "tracking_error", "error_summary",
           "write_flight_csv", "write_plots"]

AIRBORNE_M = 0.01  # m above the ground plane (at home, down = 0): counted as flying


class ReportError(RuntimeError):
    """The flight left nothing to report on (one line for the user)."""


FLIGHT_COLUMNS = (
    ["seq", "t", "mode", "armed", "mission_current", "mission_reached"]
    + [f"pos_{a}" for a in "ned"] + [f"vel_{a}" for a in "ned"]
    + [f"ref_{a}" for a in "ned"] + [f"err_{a}" for a in "ned"]
    + ["roll", "pitch", "yaw", "yaw_ref", "thrust_d"]
    + [f"eso_acc_{a}" for a in "ned"] + [f"eso_rot_{a}" for a in "xyz"]
)


def join_flight(record_csv: Path, status_payloads: list[bytes]) -> dict[str, np.ndarray]:
    """One row per StatusMsg whose step the simulator recorded: state, reference, error, estimates."""
    from controller.math import mrp
    from controller.transport import wire
    from controller.model.state import POS, REF_POS, REF_YAW, SIGMA, VEL

    statuses = []
    for buf in status_payloads:
        try:
            statuses.append(wire.StatusMsg.decode(buf))
        except wire.WireError:
            continue
    if not Path(record_csv).is_file():
        raise ReportError(f"the simulator left no recording ({record_csv})")
    rec = np.loadtxt(record_csv, delimiter=",", skiprows=1, ndmin=2)
    if rec.size == 0:
        raise ReportError("the simulator's recording is empty")
    seq_index = {int(s): i for i, s in enumerate(rec[:, 0])}
    rows = []
    for st in statuses:
        i = seq_index.get(int(st.seq))
        if i is None:
            continue
        x = rec[i, 2:18]
        if abs(rec[i, 1] - st.t) > 1e-9:
            continue  # a status not of this step (should not happen)
        pos, vel = x[POS], x[VEL]
        ref = st.reference[REF_POS]
        eul = mrp.to_euler(np.ascontiguousarray(x[SIGMA]))
        rows.append([st.seq, st.t, int(st.mode), int(st.armed), st.mission_current, st.mission_reached,
                     *pos, *vel, *ref, *(pos - ref), *eul, st.reference[REF_YAW], st.thrust_d,
                     *st.dist_accel_ned, *st.dist_rot])
    if not rows:
        raise ReportError("no controller status matched the simulator's recording")
    arr = np.array(sorted(rows, key=lambda r: r[0]), dtype=float)
    return {name: arr[:, k] for k, name in enumerate(FLIGHT_COLUMNS)}


def tracking_error(table: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) position error, and the mask of the samples flown in mode MISSION off the ground.

    On the ground the reference may lead the vehicle (a takeoff ramping up,
    a landing descending until the touchdown is confirmed) with nothing to
    track it: those samples are not tracking error.
    """
    from controller.model.enums import Mode

    err = np.column_stack([table["err_n"], table["err_e"], table["err_d"]])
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


def write_flight_csv(table: dict[str, np.ndarray], path: Path) -> None:
    ints = {"seq", "mode", "armed", "mission_current", "mission_reached"}
    cols = [table[c] for c in FLIGHT_COLUMNS]
    with open(path, "w", encoding="ascii", newline="\n") as f:
        f.write(",".join(FLIGHT_COLUMNS) + "\n")
        for k in range(len(cols[0])):
            f.write(",".join(str(int(c[k])) if name in ints else repr(float(c[k]))
                             for name, c in zip(FLIGHT_COLUMNS, cols)) + "\n")


def write_plots(table: dict[str, np.ndarray], mask: np.ndarray, mission, out: Path,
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
