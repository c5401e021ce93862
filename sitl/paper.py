"""``vtol-sitl paper``: the Section VI scenario of Wang & Su (2015), reproduced.

For every controller of the scenario (``controller/scenarios/paper.toml``:
the printed and the repaired Wang-Su law, geometric SE(3), the adaptive
backstepping reconstruction) and every nominal mass ratio ``m0/m``, fly the
spiral (58) under the disturbances (59)-(60) in process, then print Table I
beside the paper's numbers: RMS position error per axis over the whole run
and over ``t >= 10 s`` (the paper's Table I cannot include the initial
transient, see NOTES.md). The runs are independent and go to a process pool.

``--json PATH`` writes the numbers, ``--out DIR`` Figs. 3-7 as PNGs (plus a
comparison of all controllers) and one CSV of time series per run.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np
from numba import njit

from controller.math import mrp
from controller.scenario import Scenario, load_scenario, make_controller, make_trajectory

__all__ = ["main", "make_plant", "run_one", "PAPER_TABLE_1"]

PAPER_TABLE_1 = {
    "proposed": [0.0660, 0.0640, 0.0396],  # m, x y z
    "adaptive_backstepping": [0.2039, 0.4250, 0.2392],  # m, x y z
}
WINDOW_KEY = "t>=10"  # the JSON key of the second RMS window for the paper scenario (t >= 10 s)


def window_key(scenario: Scenario) -> str:
    """JSON key of the second RMS window: ``"t>=10"`` for the paper scenario."""
    return f"t>={scenario.rms_window_start:g}"


def make_plant(scenario: Scenario):
    """The scenario's true plant, at its initial state (:meth:`sitl.physics.plant.Plant.from_scenario`)."""
    from sitl.physics.plant import Plant

    return Plant.from_scenario(scenario)


def _fmt(v) -> str:
    return " ".join(f"{a:7.4f}" for a in v)


# ----------------------------------------------------------------------------
# one run (in a worker process)
# ----------------------------------------------------------------------------


@njit(cache=True)
def _attitude_series(x, sigma_d, omega_d, sig_err, om_err, euler, euler_d):
    """Per row: ``sigma~`` (C(s~) = R^T R_d, NOTES.md), ``w~ = w - C(s~) w_d``, Euler angles."""
    for k in range(x.shape[0]):
        s = x[k, 6:9].copy()
        sd = sigma_d[k].copy()
        se = mrp.error(s, sd)
        sig_err[k] = se
        om_err[k] = x[k, 9:12] - mrp.dcm(se) @ omega_d[k].copy()
        euler[k] = mrp.to_euler(s)
        euler_d[k] = mrp.to_euler(sd)


def _derived(scenario: Scenario, index: int, log, plant) -> dict[str, np.ndarray]:
    """Errors, Euler angles and the true compound disturbances of a flight (for plots and CSV)."""
    from sitl.physics.disturbances import compound_rotational, compound_translational

    nominal = scenario.nominal(index)
    d = plant.disturbance.evaluate_many(log.t)
    x = log.x
    n = x.shape[0]
    sig_err, om_err, euler, euler_d = (np.empty((n, 3)) for _ in range(4))
    _attitude_series(x, log.sigma_d, log.omega_d, sig_err, om_err, euler, euler_d)
    return {
        "pos_err": x[:, 0:3] - log.ref[:, 0:3],
        "vel_err": x[:, 3:6] - log.ref[:, 3:6],
        "sigma_err": sig_err,
        "omega_err": om_err,
        "euler": euler,
        "euler_d": euler_d,
        "d1p_true": compound_translational(x, d[:, 0:3], scenario.vehicle.mass, nominal.mass),
        "drot_true": compound_rotational(x, d[:, 3:6], scenario.vehicle.inertia_diag, nominal.inertia_diag),
    }


_CSV_COLUMNS = (
    ["t_s"]
    + [f"pos_ned_{a}_m" for a in "xyz"] + [f"vel_ned_{a}_mps" for a in "xyz"]
    + [f"sigma_{i}" for i in (1, 2, 3)] + [f"omega_body_{a}_radps" for a in "xyz"]
    + ["thrust_N"] + [f"torque_body_{a}_Nm" for a in "xyz"]
    + [f"ref_pos_ned_{a}_m" for a in "xyz"] + [f"ref_vel_ned_{a}_mps" for a in "xyz"]
    + [f"ref_acc_ned_{a}_mps2" for a in "xyz"]
    + ["thrust_d_N"] + [f"torque_d_body_{a}_Nm" for a in "xyz"]
    + [f"sigma_d_{i}" for i in (1, 2, 3)] + [f"omega_d_body_{a}_radps" for a in "xyz"]
    + [f"eso_dist_accel_ned_{a}_mps2" for a in "xyz"] + [f"true_dist_accel_ned_{a}_mps2" for a in "xyz"]
    + [f"eso_dist_rot_{a}_radps2" for a in "xyz"] + [f"true_dist_rot_{a}_radps2" for a in "xyz"]
    + ["roll_rad", "pitch_rad", "yaw_rad"]
)


def _write_csv(path: Path, log, der: dict, every: int) -> None:
    cols = np.column_stack([
        log.t, log.x, log.ref[:, 0:9], log.thrust_d, log.torque_d, log.sigma_d, log.omega_d,
        log.dist_accel_ned, der["d1p_true"], log.dist_rot, der["drot_true"], der["euler"],
    ])[::every]
    assert cols.shape[1] == len(_CSV_COLUMNS)
    np.savetxt(path, cols, delimiter=",", header=",".join(_CSV_COLUMNS), comments="", fmt="%.9g")


def _with_gains(scenario: Scenario, gains: str | None) -> Scenario:
    if gains is None:
        return scenario
    from controller.gains_file import apply_gains, read_gains_file

    return apply_gains(scenario, read_gains_file(gains), gains)


def run_one(source: str, name: str, index: int, duration: float | None = None,
            out_dir: str | None = None, csv_every: int = 10, keep_log: bool = False, gains: str | None = None) -> dict:
    """Fly controller ``name`` with nominal ratio ``index`` of scenario ``source``; returns the results.

    The result holds ``whole`` and ``window`` RMS (m, per axis), ``wall`` (s),
    ``rtf`` (real-time factor); with ``keep_log`` the flight log and derived
    series, else the position-error norm decimated for the comparison figure. ``gains``: a gains file
    (:mod:`controller.gains_file`) over the scenario's gains.
    """
    from sitl.runtime.inprocess import fly_in_process

    scenario = _with_gains(load_scenario(source), gains)
    dur = scenario.duration if duration is None else duration
    plant = make_plant(scenario)
    ctrl = make_controller(scenario, name, index)
    log = fly_in_process(plant, ctrl, make_trajectory(scenario), dur, scenario.control_dt)
    t_from = scenario.t0 + scenario.rms_window_start
    res = {
        "name": name,
        "index": index,
        "ratio": scenario.mass_ratios[index],
        "whole": log.rms().tolist(),
        "window": log.rms(t_from).tolist() if log.t[-1] >= t_from else [math.nan] * 3,
        "wall": log.wall_time,
        "rtf": log.real_time_factor,
        "finite": bool(np.all(np.isfinite(log.x))),
    }
    if out_dir is not None or keep_log:
        der = _derived(scenario, index, log, plant)
        if out_dir is not None:
            _write_csv(Path(out_dir) / f"{name}_m{scenario.mass_ratios[index]:.1f}.csv", log, der, max(1, csv_every))
        if keep_log:
            res["log"] = log
            res["derived"] = der
    dec = max(1, int(round(0.02 / scenario.control_dt)))
    res["t_dec"] = log.t[::dec]
    res["err_norm_dec"] = np.linalg.norm(log.x[::dec, 0:3] - log.ref[::dec, 0:3], axis=1)
    return res


# ----------------------------------------------------------------------------
# figures
# ----------------------------------------------------------------------------


def _figures(out: Path, fig_run: dict, all_runs: list[dict], labels: dict, ratio: float) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    log, der = fig_run["log"], fig_run["derived"]
    t = log.t
    title = f"{labels[fig_run['name']]}, m0/m = {ratio:g}"
    axes_names = ("x (N)", "y (E)", "z (D)")
    paths = []

    def save(fig, fname):
        p = out / fname
        fig.tight_layout()
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)

    # Fig. 3: trajectory in 3-D (up = -down for readability)
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(log.ref[:, 0], log.ref[:, 1], -log.ref[:, 2], "k--", lw=1.0, label="reference (58)")
    ax.plot(log.x[:, 0], log.x[:, 1], -log.x[:, 2], "C0", lw=1.2, label="vehicle")
    ax.scatter([log.x[0, 0]], [log.x[0, 1]], [-log.x[0, 2]], c="C3", s=20, label="start")
    ax.set_xlabel("north, m")
    ax.set_ylabel("east, m")
    ax.set_zlabel("up, m")
    ax.set_title(f"Fig. 3: trajectory tracking\n{title}")
    ax.legend()
    save(fig, "fig3_trajectory.png")

    # Fig. 4: position and velocity errors
    fig, axs = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i in range(3):
        axs[0].plot(t, der["pos_err"][:, i], label=axes_names[i])
        axs[1].plot(t, der["vel_err"][:, i], label=axes_names[i])
    axs[0].set_ylabel("position error, m")
    axs[1].set_ylabel("velocity error, m/s")
    axs[1].set_xlabel("t, s")
    axs[0].legend()
    axs[0].set_title(f"Fig. 4: tracking errors of position and velocity, {title}")
    for a in axs:
        a.grid(alpha=0.3)
    save(fig, "fig4_position_velocity_errors.png")

    # Fig. 5: MRP and angular-rate errors
    fig, axs = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i in range(3):
        axs[0].plot(t, der["sigma_err"][:, i], label=f"sigma~{i + 1}")
        axs[1].plot(t, der["omega_err"][:, i], label=f"omega~{i + 1}")
    axs[0].set_ylabel("MRP error")
    axs[1].set_ylabel("angular-rate error, rad/s")
    axs[1].set_xlabel("t, s")
    axs[0].legend()
    axs[1].legend()
    axs[0].set_title(f"Fig. 5: attitude errors, {title}")
    for a in axs:
        a.grid(alpha=0.3)
    save(fig, "fig5_attitude_errors.png")

    # Fig. 6: ESO estimates vs the true compound disturbances
    fig, axs = plt.subplots(3, 2, figsize=(11, 7), sharex=True)
    for i in range(3):
        a = axs[i, 0]
        a.plot(t, der["d1p_true"][:, i], "k", lw=1.0, label="true d1'")
        a.plot(t, log.dist_accel_ned[:, i], "C1--", lw=1.0, label="ESO z2")
        a.set_ylabel(f"{axes_names[i]}, m/s^2")
        a = axs[i, 1]
        a.plot(t, der["drot_true"][:, i], "k", lw=1.0, label="true w_dot - J0^-1 tau")
        a.plot(t, log.dist_rot[:, i], "C1--", lw=1.0, label="ESO estimate")
        a.set_ylabel(f"axis {i + 1}, rad/s^2")
        for b in axs[i]:
            b.grid(alpha=0.3)
    axs[0, 0].set_title("translational compound disturbance")
    axs[0, 1].set_title("rotational (body angular acceleration)")
    axs[0, 0].legend(fontsize=8)
    axs[0, 1].legend(fontsize=8)
    axs[2, 0].set_xlabel("t, s")
    axs[2, 1].set_xlabel("t, s")
    fig.suptitle(f"Fig. 6: ESO estimates vs true compound disturbances, {title}")
    save(fig, "fig6_eso_estimates.png")

    # Fig. 7: Euler angles
    fig, axs = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for i, nm in enumerate(("roll", "pitch", "yaw")):
        axs[i].plot(t, np.degrees(der["euler"][:, i]), "C0", label="vehicle")
        axs[i].plot(t, np.degrees(der["euler_d"][:, i]), "k--", lw=0.8, label="desired")
        axs[i].set_ylabel(f"{nm}, deg")
        axs[i].grid(alpha=0.3)
    axs[0].legend()
    axs[2].set_xlabel("t, s")
    axs[0].set_title(f"Fig. 7: roll, pitch and yaw, {title}")
    save(fig, "fig7_euler_angles.png")

    # Comparison: position-error norm of every controller at this ratio
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for r in all_runs:
        if r["ratio"] == ratio:
            ax.semilogy(r["t_dec"], np.maximum(r["err_norm_dec"], 1e-6), lw=1.0, label=labels[r["name"]])
    ax.set_xlabel("t, s")
    ax.set_ylabel("|position error|, m")
    ax.set_title(f"Position error of every controller, m0/m = {ratio:g}")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    save(fig, "comparison_position_error.png")
    return paths


# ----------------------------------------------------------------------------
# table and CLI
# ----------------------------------------------------------------------------


def _table(scenario: Scenario, results: dict, labels: dict, window_s: float, paper: dict) -> str:
    wk = window_key(scenario)
    lines = []
    w = f"t >= {window_s:g} s"
    lines.append(f"Table I: RMS position error per axis (m); whole run and {w}")
    lines.append(f"{'controller':30s} {'m0/m':>5s}   {'whole: x       y       z':28s}  {w + ': x       y       z'}")
    for key, v in paper.items():
        lines.append(f"{'paper, ' + key.replace('_', ' '):30s} {'':5s}   {_fmt(v)}")
    for name, by_ratio in results.items():
        for key in sorted(by_ratio, key=float):
            r = by_ratio[key]
            flag = ""
            if all(math.isfinite(a) for a in r[wk]) and "proposed" in paper:
                beats = all(a < b for a, b in zip(r[wk], paper["proposed"]))
                flag = "  beats Table I" if beats else ""
            lines.append(f"{labels[name]:30s} {key:>5s}   {_fmt(r['whole'])}   {_fmt(r[wk])}{flag}")
    return "\n".join(lines)


def build_parser(prog: str = "vtol-sitl paper") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=prog,
        description="The Section VI scenario of Wang & Su (2015), reproduced: Table I beside the paper's "
                    "numbers, Figs. 3-7 and the time series.")
    p.add_argument("--scenario", default="paper", help="shipped scenario name or TOML path (default: paper)")
    p.add_argument("--duration", type=float, default=None, help="seconds per run (default: the scenario's, 100)")
    p.add_argument("--controllers", default=None,
                   help="comma-separated controller names (default: all of the scenario)")
    p.add_argument("--ratios", default=None, help="comma-separated m0/m ratios (default: the scenario's)")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--json", dest="json_path", default=None, metavar="PATH", help="write the numbers as JSON")
    p.add_argument("--out", default="out/paper", metavar="DIR",
                   help="write Figs. 3-7 (PNG) and the time series (CSV) here (default: out/paper)")
    p.add_argument("--no-out", action="store_true", help="write no figures and no CSV")
    p.add_argument("--figure-run", default="wang_su_repaired:0.9", metavar="NAME:RATIO",
                   help="the run drawn in Figs. 3-7 (default wang_su_repaired:0.9)")
    p.add_argument("--csv-every", type=int, default=10,
                   help="write every N-th control period to CSV (default 10: 50 Hz)")
    p.add_argument("--noise", action="store_true",
                   help="instead of Table I: RMS against the ESO bandwidths (WS_W0_*, WS_W1) on the true state and "
                        "on the EKF with PX4's sensor noise, beside SE(3) and backstepping, and the ESO estimate "
                        "under Dryden turbulence (sitl.paper_noise; the first of --ratios)")
    p.add_argument("--seed", type=int, default=0, help="with --noise: seed of the sensor noise and turbulence")
    p.add_argument("--gains", default=None, metavar="FILE",
                   help="a gains file over the scenario's gains (vtol-sitl tune writes one); not with --noise")
    return p


def main(argv: list[str] | None = None, prog: str = "vtol-sitl paper") -> int:
    args = build_parser(prog).parse_args(argv)
    try:
        scenario = load_scenario(args.scenario)
        if args.gains and args.noise:
            raise ValueError("--gains does not apply to --noise (it sweeps the bandwidths itself)")
        scenario = _with_gains(scenario, args.gains)
    except ValueError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2
    source = scenario.source if Path(args.scenario).exists() else args.scenario
    names = [c.name for c in scenario.controllers]
    if args.controllers:
        want = [n.strip() for n in args.controllers.split(",") if n.strip()]
        bad = [n for n in want if n not in names]
        if bad:
            print(f"{prog}: error: unknown controllers {bad}; scenario has {names}", file=sys.stderr)
            return 2
        names = want
    idx = list(range(len(scenario.mass_ratios)))
    if args.ratios:
        want_r = [float(r) for r in args.ratios.split(",")]
        idx = [i for i, r in enumerate(scenario.mass_ratios) if any(abs(r - w) < 1e-9 for w in want_r)]
        if len(idx) != len(want_r):
            print(f"{prog}: error: ratios must be among {scenario.mass_ratios}", file=sys.stderr)
            return 2
    fig_name, _, fig_ratio = args.figure_run.partition(":")
    fig_ratio = float(fig_ratio or scenario.mass_ratios[0])
    if (args.duration is not None and not args.duration > 0) or args.jobs < 1 or args.csv_every < 1:
        print(f"{prog}: error: --duration must be > 0, --jobs and --csv-every >= 1", file=sys.stderr)
        return 2
    out = None
    if args.out and not args.no_out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
    labels = {c.name: c.label for c in scenario.controllers}

    # Import and compile every controller once here (the workers fork from this process);
    # a controller whose module is missing is reported and skipped.
    runnable = []
    for n in names:
        try:
            from sitl.runtime.inprocess import fly_in_process

            fly_in_process(make_plant(scenario), make_controller(scenario, n, idx[0]), make_trajectory(scenario),
                2 * scenario.control_dt, scenario.control_dt)
            runnable.append(n)
        except ImportError as e:
            print(f"skipped {n}: {e}", file=sys.stderr)
    resolved = {}
    for n in runnable:
        import dataclasses

        g = make_controller(scenario, n, idx[0]).gains
        resolved[n] = {f.name: getattr(g, f.name) for f in dataclasses.fields(g)}
    if not runnable:
        print(f"{prog}: error: no controller could be imported", file=sys.stderr)
        return 2
    if fig_name not in runnable:
        fig_name = runnable[0]
    if not any(abs(scenario.mass_ratios[i] - fig_ratio) < 1e-9 for i in idx):
        fig_ratio = scenario.mass_ratios[idx[0]]

    if args.noise:
        from sitl.paper_noise import noise_study

        return noise_study(source, runnable, idx[0], scenario.mass_ratios[idx[0]], args.seed, args.duration,
                           args.jobs, out, args.json_path, labels)
    jobs = [(n, i) for n in runnable for i in idx]
    for n in runnable:
        print(f"gains {n}: " + ", ".join(f"{k}={v:g}" for k, v in resolved[n].items()))
    dur = scenario.duration if args.duration is None else args.duration
    print(f"{scenario.name}: {len(runnable)} controllers x {len(idx)} mass ratios, {dur:g} s each, "
          f"plant {scenario.plant_dt * 1e3:g} ms / control {scenario.control_dt * 1e3:g} ms, "
          f"{max(1, args.jobs)} workers", flush=True)
    results_list = []
    t_start = time.perf_counter()
    ctx = mp.get_context("fork") if sys.platform.startswith("linux") else mp.get_context("spawn")
    with ProcessPoolExecutor(max_workers=max(1, args.jobs), mp_context=ctx) as pool:
        futs = {}
        for n, i in jobs:
            keep = n == fig_name and abs(scenario.mass_ratios[i] - fig_ratio) < 1e-9 and out is not None
            f = pool.submit(run_one, source, n, i, args.duration, str(out) if out else None, args.csv_every, keep,
                            args.gains)
            futs[f] = (n, i)
        for k, f in enumerate(as_completed(futs), 1):
            n, i = futs[f]
            r = f.result()
            results_list.append(r)
            print(f"[{k:2d}/{len(jobs)}] {n:18s} m0/m={r['ratio']:.1f}  {r['wall']:5.2f} s "
                  f"({r['rtf']:5.1f}x real time)  RMS t>={scenario.rms_window_start:g}s: {_fmt(r['window'])} m",
                  flush=True)
    elapsed = time.perf_counter() - t_start

    results: dict[str, dict] = {}
    for n in runnable:
        results[n] = {}
        for i in idx:
            r = next(r for r in results_list if r["name"] == n and r["index"] == i)
            results[n][f"{scenario.mass_ratios[i]:.1f}"] = {"whole": r["whole"], window_key(scenario): r["window"]}
    paper = {k: list(v) for k, v in scenario.paper_table_1.items()} or PAPER_TABLE_1
    print()
    print(_table(scenario, results, labels, scenario.rms_window_start, paper))
    print(f"\n{len(jobs)} runs in {elapsed:.1f} s wall")

    if args.json_path:
        doc = {
            "controllers": results,
            "paper_table_1": paper,
            "gains": resolved,
            "scenario": scenario.name,
            "duration_s": dur,
            "rms_windows": {"whole": f"t >= {scenario.t0:g} s", window_key(scenario): f"t >= {scenario.t0 + scenario.rms_window_start:g} s"},
            "units": "m",
        }
        Path(args.json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json_path).write_text(json.dumps(doc, indent=2) + "\n")
        print(f"wrote {args.json_path}")
    if out is not None:
        fig_run = next(r for r in results_list if "log" in r)
        paths = _figures(out, fig_run, results_list, labels, fig_ratio)
        print(f"wrote {len(paths)} figures and {len(jobs)} CSV files to {out.resolve()}{os.sep}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
