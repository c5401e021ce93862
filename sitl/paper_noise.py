"""``vtol-sitl paper --noise``: the trade the paper never shows, ESO bandwidth against sensor noise.

An extended state observer's bandwidth buys disturbance rejection with noise
sensitivity; Section VI flies on the true state, where more bandwidth only
helps. Here the paper's scenario (spiral (58), disturbances (59)-(60),
``m0/m`` of ``--ratios``, the first by default) is flown in process:

1. the repaired Wang-Su law for each translational ESO bandwidth
   ``w0`` (``WS_W0_XY = WS_W0_Z``, ``WS_W1`` at its default) and each
   rotational one ``w1`` (``WS_W0_*`` at their default), once on the true
   state and once on the EKF (:mod:`controller.estimation.ekf`) fed PX4's
   SITL sensor noise (:mod:`sitl.sensors`, ``--seed``);
2. SE(3) and the adaptive backstepping reconstruction on the same two;
3. the repaired law at its default bandwidths on the EKF in moderate Dryden
   turbulence with a 5 m/s mean wind from the north (on top of (59)-(60)):
   the ESO's estimate ``z2`` against the true compound disturbance ``d1'``
   (which now includes the drag of the wind);
4. the EKF itself on that flight: its position, velocity and attitude
   errors against the truth and its NEES (9 degrees of freedom) against the
   95 % bounds, without and with a 10 s GPS outage.

Printed: the RMS position error per axis after the transient (``t >= 10 s``)
of every run; written with ``--out``: ``noise_trade.png`` (RMS norm against
bandwidth) and ``eso_dryden.png``; with ``--json``: every number.
"""

from __future__ import annotations

import dataclasses
import json
import math
import multiprocessing as mp
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

__all__ = ["W0_VALUES", "W1_VALUES", "run_noise_one", "run_ekf_one", "EkfWatch", "noise_study"]

W0_VALUES = (2.5, 5.0, 10.0, 20.0, 40.0, 80.0)  # rad/s, translational ESO bandwidth (x, y and z)
W1_VALUES = (10.0, 20.0, 40.0, 80.0, 160.0, 320.0)  # rad/s, rotational ESO bandwidth
DRYDEN_MEAN_WIND = (-5.0, 0.0, 0.0)  # m/s NED: 5 m/s from the north


def run_noise_one(source: str, name: str, index: int, gains: dict, noise: bool, seed: int,
                  duration: float | None, wind: str = "none", keep: bool = False) -> dict:
    """One in-process flight of the scenario: controller ``name`` with ``gains`` overrides, on the EKF with
    sensor noise (``noise``) or on the true state, in ``wind`` turbulence."""
    from controller.estimation.ekf import Ekf
    from controller.scenario import load_scenario, make_controller, make_trajectory
    from sitl.physics.wind import WindParams
    from sitl.physics.world import World
    from sitl.runtime.inprocess import fly
    from sitl.physics.factory import build_plant
    from sitl.sensors.suite import SensorConfig

    sc = load_scenario(source)
    dur = sc.duration if duration is None else duration
    wp = WindParams(mean_ned=DRYDEN_MEAN_WIND, turbulence=wind) if wind != "none" else None
    plant = build_plant(sc, wind=wp)
    if noise or wp is not None:
        plant = World(plant, sensors=SensorConfig() if noise else None, wind=wp, seed=seed)
    ctrl = make_controller(sc, name, index)
    if gains:
        ctrl.set_gains(dataclasses.replace(ctrl.gains, **gains))
    log = fly(plant, ctrl, make_trajectory(sc), dur, sc.control_dt, estimator=Ekf() if noise else None)
    t_from = sc.t0 + sc.rms_window_start
    res = {"name": name, "index": index, "gains": gains, "noise": noise, "wind": wind,
           "w0": getattr(ctrl.gains, "w0_xy", None), "w1": getattr(ctrl.gains, "w1", None),
           "whole": log.rms().tolist(), "window": _window(log, t_from), "wall": log.wall_time,
           "finite": bool(np.all(np.isfinite(log.x)))}
    if log.x_est is not None:
        e = log.x_est[:, 0:3] - log.x[:, 0:3]
        res["estimate_rms"] = np.sqrt(np.mean(e[log.t >= t_from] ** 2, axis=0)).tolist()
    if keep:
        from sitl.physics.disturbances import compound_translational

        d1 = log.dist_true[:, 0:3] if log.dist_true is not None else plant.disturbance.evaluate_many(log.t)[:, 0:3]
        true = compound_translational(log.x, d1, sc.vehicle.mass, sc.nominal(index).mass)
        dec = max(1, int(round(0.02 / sc.control_dt)))
        res["t"] = log.t[::dec]
        res["z2"] = log.dist_accel_ned[::dec]
        res["d1p"] = true[::dec]
        sel = log.t >= min(t_from, log.t[-1])
        res["eso_error_rms"] = np.sqrt(np.mean((log.dist_accel_ned[sel] - true[sel]) ** 2, axis=0)).tolist()
        res["d1p_rms"] = np.sqrt(np.mean((true[sel] - true[sel].mean(axis=0)) ** 2, axis=0)).tolist()
    return res


def _window(log, t_from: float) -> list[float]:
    """RMS per axis from ``t_from`` (nan when the flight ended before)."""
    return log.rms(t_from).tolist() if log.t[-1] >= t_from else [math.nan] * 3


class EkfWatch:
    """An estimator wrapped to record, every period, its error against the truth, its NEES and its 1-sigma."""

    name = "ekf"
    needs_measurements = True

    def __init__(self, ekf) -> None:
        self.ekf = ekf
        self.err, self.nees, self.sd, self.t = [], [], [], []

    def reset(self, t, x):
        self.ekf.reset(t, x)

    def update(self, t, x, meas):
        out = self.ekf.update(t, x, meas)
        self.t.append(t)
        self.err.append(self.ekf.error_state(x))
        self.nees.append(self.ekf.nees(x))
        self.sd.append(np.sqrt(np.diag(self.ekf.covariance)[:9]))
        return out


NEES_DOF = 9  # position, velocity, attitude


def run_ekf_one(source: str, index: int, seed: int, duration: float | None, outage=None) -> dict:
    """The repaired law on the EKF along the spiral: the EKF's errors against the truth and its consistency
    (NEES), optionally through a GPS ``outage`` ``(start, duration)`` (s)."""
    from scipy.stats import chi2

    from controller.estimation.ekf import Ekf
    from controller.scenario import load_scenario, make_controller, make_trajectory
    from sitl.physics.world import World
    from sitl.runtime.inprocess import fly
    from sitl.physics.factory import build_plant
    from sitl.sensors.gps import GpsParams
    from sitl.sensors.suite import SensorConfig

    sc = load_scenario(source)
    dur = sc.duration if duration is None else duration
    gps = GpsParams(outages=(tuple(outage),)) if outage else GpsParams()
    world = World(build_plant(sc), sensors=SensorConfig(gps=gps), seed=seed)
    est = EkfWatch(Ekf())
    log = fly(world, make_controller(sc, "wang_su_repaired", index), make_trajectory(sc), dur, sc.control_dt,
              estimator=est)
    t = np.array(est.t)
    err = np.array(est.err)
    nees = np.array(est.nees)
    lo, hi = chi2.ppf([0.025, 0.975], NEES_DOF)
    res = {"outage": list(outage) if outage else None, "seed": seed, "duration_s": dur,
           "pos_err_rms_m": np.sqrt(np.mean(err[:, 0:3] ** 2, axis=0)).tolist(),
           "vel_err_rms_mps": np.sqrt(np.mean(err[:, 3:6] ** 2, axis=0)).tolist(),
           "att_err_rms_deg": np.degrees(np.sqrt(np.mean(err[:, 6:9] ** 2, axis=0))).tolist(),
           "nees_mean": float(nees.mean()), "nees_bounds": [float(lo), float(hi)],
           "nees_inside": float(np.mean((nees >= lo) & (nees <= hi))),
           "tracking_rms_m": _window(log, sc.t0 + sc.rms_window_start),
           "stats": est.ekf.stats}
    if outage:
        a, b = outage[0], outage[0] + outage[1]
        h = np.linalg.norm(err[:, 0:2], axis=1)
        sd = np.array(est.sd)[:, 0]
        res.update({"horiz_err_before_m": float(h[(t > a - 5) & (t < a)].max()),
                    "horiz_err_worst_in_outage_m": float(h[(t >= a) & (t < b)].max()),
                    "horiz_err_5s_after_m": float(h[(t > b + 5) & (t < b + 10)].max()),
                    "horiz_sd_end_of_outage_m": float(sd[(t >= a) & (t < b)].max())})
    return res


def _jobs(names: list[str], index: int, seed: int, duration, w1_default: float) -> list[tuple]:
    jobs = []
    if "wang_su_repaired" in names:
        for w0 in W0_VALUES:
            for noise in (False, True):
                jobs.append(("wang_su_repaired", index, {"w0_xy": w0, "w0_z": w0}, noise, seed, duration))
        for w1 in W1_VALUES:
            if w1 == w1_default:
                continue  # flown in the w0 sweep
            for noise in (False, True):
                jobs.append(("wang_su_repaired", index, {"w1": w1}, noise, seed, duration))
    for base in ("se3", "backstepping"):
        if base in names:
            for noise in (False, True):
                jobs.append((base, index, {}, noise, seed, duration))
    return jobs


def noise_study(source: str, names: list[str], index: int, ratio: float, seed: int, duration, jobs_n: int,
                out: Path | None, json_path: str | None, labels: dict) -> int:
    """Run the study (module docstring); print the table, write the figures and the JSON."""
    from controller.scenario import load_scenario, make_controller

    sc = load_scenario(source)
    g = make_controller(sc, "wang_su_repaired", index).gains
    jobs = _jobs(names, index, seed, duration, g.w1)
    t0 = time.perf_counter()
    ctx = mp.get_context("fork") if sys.platform.startswith("linux") else mp.get_context("spawn")
    with ProcessPoolExecutor(max_workers=max(1, jobs_n), mp_context=ctx) as pool:
        futs = [pool.submit(run_noise_one, source, *j) for j in jobs]
        dryden = pool.submit(run_noise_one, source, "wang_su_repaired", index, {}, True, seed, duration,
                             "moderate", True) if "wang_su_repaired" in names else None
        dur = sc.duration if duration is None else duration
        ekf_runs = [pool.submit(run_ekf_one, source, index, seed, duration)]
        if dur >= 35.0:  # room for 10 s of outage and 10 s after it
            ekf_runs.append(pool.submit(run_ekf_one, source, index, seed, duration, (0.4 * dur, 10.0)))
        results = [f.result() for f in futs]
        dry = dryden.result() if dryden is not None else None
        ekf = ekf_runs[0].result()
        ekf_outage = ekf_runs[1].result() if len(ekf_runs) > 1 else None
    elapsed = time.perf_counter() - t0
    print(_table(results, labels, ratio))
    if dry is not None:
        e = dry["eso_error_rms"]
        print(f"\nESO z2 vs true d1' under moderate Dryden turbulence (5 m/s mean wind), on the EKF, t >= 10 s: "
              f"error RMS {e[0]:.3f} / {e[1]:.3f} / {e[2]:.3f} m/s^2 against a d1' varying by "
              f"{dry['d1p_rms'][0]:.3f} / {dry['d1p_rms'][1]:.3f} / {dry['d1p_rms'][2]:.3f} m/s^2 RMS; "
              f"tracking RMS {_fmt(dry['window'])} m")
    print(f"\nThe EKF on the spiral (repaired law, PX4 sensor noise, seed {seed}): position error RMS "
          f"{_fmt(ekf['pos_err_rms_m'])} m, attitude {' / '.join(f'{a:.3f}' for a in ekf['att_err_rms_deg'])} deg; "
          f"NEES mean {ekf['nees_mean']:.2f} ({NEES_DOF} dof), {100 * ekf['nees_inside']:.1f} % of the run inside its "
          f"95 % bounds [{ekf['nees_bounds'][0]:.2f}, {ekf['nees_bounds'][1]:.2f}]")
    o = ekf_outage
    if o is not None:
        print(f"A 10 s GPS outage from t = {o['outage'][0]:g} s: horizontal error {o['horiz_err_before_m']:.3f} m "
              f"before, {o['horiz_err_worst_in_outage_m']:.3f} m at worst (1-sigma {o['horiz_sd_end_of_outage_m']:.3f} "
              f"m), {o['horiz_err_5s_after_m']:.3f} m 5-10 s after; NEES {100 * o['nees_inside']:.1f} % inside")
    print(f"\n{len(results) + (dry is not None) + 1 + (o is not None)} runs in {elapsed:.1f} s wall")
    if json_path:
        doc = {"ratio": ratio, "seed": seed, "w0_values": W0_VALUES, "w1_values": W1_VALUES,
               "runs": results, "rms_window": "t >= 10 s", "units": "m",
               "dryden": {k: v for k, v in (dry or {}).items() if k not in ("t", "z2", "d1p")},
               "ekf": ekf, "ekf_gps_outage": ekf_outage}
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(doc, indent=2) + "\n")
        print(f"wrote {json_path}")
    if out is not None:
        paths = _figures(out, results, dry, labels, ratio, g.w0_xy, g.w1)
        print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0


def _fmt(v) -> str:
    return " / ".join(f"{a:.4f}" for a in v)


def _norm(v) -> float:
    return float(math.sqrt(sum(a * a for a in v)))


def _row_label(r: dict, labels: dict) -> str:
    label = labels.get(r["name"], r["name"])
    return f"{label}, w0 = {r['w0']:g}, w1 = {r['w1']:g} rad/s" if r["w0"] is not None else label


def _find(results: list[dict], name: str, noise: bool, w0=None, w1=None) -> dict | None:
    return next((r for r in results if r["name"] == name and r["noise"] == noise
                 and (w0 is None or r["w0"] == w0) and (w1 is None or r["w1"] == w1)), None)


def _table(results: list[dict], labels: dict, ratio: float) -> str:
    lines = [f"RMS position error per axis after the transient (t >= 10 s), m; m0/m = {ratio:g}",
             f"{'controller':44s} {'true state: x / y / z':26s}   {'EKF on PX4 sensor noise: x / y / z':34s}  "
             "EKF position error: x / y / z"]
    for a in results:
        if a["noise"]:
            continue
        b = _find(results, a["name"], True, a["w0"], a["w1"])
        lines.append(f"{_row_label(a, labels):44s} {_fmt(a['window']):26s}   {_fmt(b['window']):34s}  "
                     f"{_fmt(b['estimate_rms'])}")
    return "\n".join(lines)


def _figures(out: Path, results: list[dict], dry: dict | None, labels: dict, ratio: float, w0_default: float,
             w1_default: float) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    paths = []
    fig, axs = plt.subplots(1, 2, figsize=(11, 5.0), sharey=True)
    sweeps = ((axs[0], W0_VALUES, lambda v: (v, w1_default), f"translational ESO bandwidth w0, rad/s (w1 = {w1_default:g})"),
              (axs[1], W1_VALUES, lambda v: (w0_default, v), f"rotational ESO bandwidth w1, rad/s (w0 = {w0_default:g})"))
    for ax, values, at, xlabel in sweeps:
        for noise, style, text in ((False, "C0o-", "true state"), (True, "C3s-", "EKF, PX4 sensor noise")):
            ys = [_norm(r["window"]) if (r := _find(results, "wang_su_repaired", noise, *at(v))) else math.nan
                  for v in values]
            ax.loglog(values, ys, style, label=f"Wang-Su repaired, {text}")
        for base, color in (("se3", "C2"), ("backstepping", "C4")):
            for noise, ls in ((False, ":"), (True, "--")):
                r = _find(results, base, noise)
                if r is not None:
                    ax.axhline(_norm(r["window"]), color=color, ls=ls, lw=1.0,
                               label=f"{labels.get(base, base)}, {'EKF' if noise else 'true state'}")
        ax.set_xlabel(xlabel)
        ax.set_xticks(values)
        ax.xaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
        ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        ax.grid(alpha=0.3, which="both")
    axs[0].set_ylabel("|RMS position error| (t >= 10 s), m")
    handles, names = axs[0].get_legend_handles_labels()
    fig.legend(handles, names, fontsize=8, loc="lower center", ncol=3)
    fig.suptitle(f"ESO bandwidth against sensor noise, paper scenario, m0/m = {ratio:g}")
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    p = out / "noise_trade.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths.append(p)
    if dry is not None:
        fig, axs = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
        for i, nm in enumerate(("x (N)", "y (E)", "z (D)")):
            axs[i].plot(dry["t"], dry["d1p"][:, i], "k", lw=0.9, label="true d1' (with the drag of the wind)")
            axs[i].plot(dry["t"], dry["z2"][:, i], "C1", lw=0.8, alpha=0.85, label="ESO z2 (on the EKF)")
            axs[i].set_ylabel(f"{nm}, m/s^2")
            axs[i].grid(alpha=0.3)
        axs[0].legend(fontsize=8)
        axs[2].set_xlabel("t, s")
        axs[0].set_title("ESO estimate vs true compound disturbance: (59)-(60) + moderate Dryden turbulence, "
                         "5 m/s mean wind", fontsize=9)
        fig.tight_layout()
        p = out / "eso_dryden.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths
