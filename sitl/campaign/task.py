"""One flight of a campaign: a case's scenario, one controller, flown and measured.

:func:`make_tasks` turns a spec into the campaign's tasks, in table order
(case-major, then the spec's controllers), each a plain ``dict`` a worker can
receive; :func:`run_task` flies one and returns its row. A task's ``key`` is a
hash of everything that decides its row (the case's scenario document, the
controller, the duration, the RMS window, the criteria, the path), so a row
already written is never flown again and the same inputs give the same key on
any machine. ``case_key`` hashes the case alone: the controllers of a case
share it (paired design).

With an ``[environment]`` (the spec's sensors, estimator and wind), the case
also carries a noise seed of its own (from the spec's seed and the case's
index), so the controllers of a case meet the same sensor noise and the same
turbulence; the environment and that seed are part of the case's hash.
``gains`` (``{controller: {field: value}}``, e.g. a tuner's trial) go over
the controllers' gains in every case's document.

Two paths fly a task:

- ``inprocess`` (default): :func:`sitl.runtime.inprocess.fly_in_process` in the worker;
- ``stack``: the scenario document written to a TOML file and flown through the
  three processes (``python -m sitl --scenario FILE --speed 0 --record CSV``,
  ``python -m controller --scenario FILE --controller NAME``, ``python -m link``)
  by :class:`sitl.runtime.launcher.Stack`; metrics from the simulator's CSV.

A flight that diverges (a non-finite command or state, an overflow) is a failed
row with ``reason`` ``diverged: ...``; any other exception a failed row with
``error: ...``; never an exception out of the worker.
"""

from __future__ import annotations

import math
import os
import socket
import tempfile
import time
from pathlib import Path

import numpy as np

from sitl.campaign.case import case_document
from sitl.campaign.metrics import failed_metrics, flight_metrics
from sitl.campaign.spec import CampaignSpec, canonical_hash

__all__ = ["MODES", "make_tasks", "run_task", "failed_row", "fly_stack", "noise_seed"]

MODES = ("inprocess", "stack")


def noise_seed(seed: int, case: int) -> int:
    """The seed of case ``case``'s sensor noise and turbulence in a campaign of seed ``seed``."""
    return int(np.random.SeedSequence([seed, case]).generate_state(1)[0])


def make_tasks(spec: CampaignSpec, cases: int | None = None, controllers=None, mode: str = "inprocess",
               gains=None) -> list[dict]:
    """The tasks of the first ``cases`` cases (default all) for ``controllers`` (default the spec's), with
    ``gains`` (``{controller: {field: value}}``) over the controllers' own."""
    from sitl.campaign.case import with_controller_gains

    n = spec.cases if cases is None else cases
    ctrls = list(spec.controllers if controllers is None else controllers)
    crit = {k: getattr(spec.criteria, k) for k in spec.criteria.__dataclass_fields__}
    env = dict(spec.environment)
    tasks = []
    for i in range(n):
        inputs = {k: float(v[i]) for k, v in spec.values.items()}
        doc = case_document(spec.scenario_doc, inputs, duration=spec.duration, rms_window_start=spec.rms_window_start)
        for c, g in (gains or {}).items():
            with_controller_gains(doc, c, g)
        what = {"scenario": doc, "duration": spec.duration, "window": spec.rms_window_start, "seed": spec.seed}
        if env:
            env["noise_seed"] = noise_seed(spec.seed, i)
            what["environment"] = env
        case_key = canonical_hash(what)[:16]
        for c in ctrls:
            key = canonical_hash({"case": case_key, "controller": c, "criteria": crit, "mode": mode})[:16]
            tasks.append({
                "key": key, "case_key": case_key, "case": i, "seed": spec.seed, "controller": c, "inputs": inputs,
                "doc": doc, "environment": dict(env),
                "duration": spec.duration, "window": spec.rms_window_start, "criteria": crit, "mode": mode,
            })
    return tasks


def _criteria(d: dict):
    from sitl.campaign.spec import Criteria

    return Criteria(**d)


def _wind(env: dict):
    from sitl.physics.wind import WindParams

    wp = WindParams(mean_ned=tuple(env.get("wind_mean_ned", (0.0, 0.0, 0.0))), turbulence=env.get("wind", "none"))
    return wp if wp.active else None


def _fly_inprocess(scenario, controller: str, duration: float, env: dict | None = None):
    from controller.scenario import make_controller, make_trajectory
    from sitl.physics.plant import Plant
    from sitl.runtime.inprocess import fly_in_process

    if not env:
        plant, estimator = Plant.from_scenario(scenario), None
    else:
        from controller.estimation.ekf import Ekf
        from sitl.physics.world import World
        from sitl.physics.factory import build_plant
        from sitl.sensors.suite import SensorConfig

        wp, seed = _wind(env), int(env["noise_seed"])
        plant = build_plant(scenario, wind=wp, seed=seed)
        if env["sensors"] or wp is not None:
            plant = World(plant, sensors=SensorConfig() if env["sensors"] else None, wind=wp, seed=seed)
        estimator = Ekf() if env["estimator"] == "ekf" else None
    log = fly_in_process(plant, make_controller(scenario, controller, 0), make_trajectory(scenario), duration,
                         scenario.control_dt, estimator=estimator)
    return log.t, log.x, log.ref[:, 0:3]


def _stack_environment(env: dict | None) -> tuple[list[str], list[str]]:
    """Simulator and controller arguments of an environment (:func:`sitl.runtime.launcher.flight_environment_args`)."""
    if not env:
        return [], []
    from sitl.runtime.launcher import flight_environment_args

    sim, ctl = flight_environment_args(env["estimator"], env["sensors"], env["wind"], int(env["noise_seed"]))
    if any(env.get("wind_mean_ned", ())):
        sim += ["--wind-mean", ",".join(repr(float(v)) for v in env["wind_mean_ned"])]
        if "--seed" not in sim:
            sim += ["--seed", str(int(env["noise_seed"]))]
    return sim, ctl


def fly_stack(doc: dict, controller: str, duration: float, work_dir: str | Path | None = None,
              ready_timeout: float = 90.0, env: dict | None = None):
    """Fly scenario document ``doc`` through the three processes; returns ``(t, x, ref_pos)``.

    Raises ``RuntimeError`` when a process dies or the simulator fails.
    """
    import tomli_w

    from controller.scenario import make_trajectory, scenario_from_dict
    from controller.transport.ports import free_udp_port
    from sitl.runtime.errors import LaunchError
    from sitl.runtime.launcher import Stack, StackOptions

    with tempfile.TemporaryDirectory(prefix="vtol-campaign-", dir=work_dir) as tmp:
        tmp = Path(tmp)
        path = tmp / "case.toml"
        path.write_text(tomli_w.dumps(doc))
        record = tmp / "record.csv"
        sim_env, ctl_env = _stack_environment(env)
        opts = StackOptions(
            speed=0.0, record=record, mavsdk=False, fixed_vehicle_ports=False, gcs_port=free_udp_port(),
            log_dir=tmp / "logs", ready_timeout=ready_timeout,
            sim_args=["--scenario", str(path), "--duration", repr(float(duration))] + sim_env,
            controller_args=["--scenario", str(path), "--controller", controller, "--nominal-index", "0"] + ctl_env,
        )
        stack = Stack(opts)
        try:
            try:
                stack.start()
                stack.watch(poll=0.05)  # until a process ends: the simulator, at the end of the flight
            except LaunchError:
                pass  # a short flight can end before the adapter is ready: the simulator's status decides
        finally:
            stack.stop()
        sim = next(p for p in stack.processes if p.name == "sim")
        if sim.returncode != 0:
            raise RuntimeError(f"stack: {sim.why()}")
        data = np.loadtxt(record, delimiter=",", skiprows=1, ndmin=2)
        n = int(round(duration / scenario_from_dict(doc, "case").control_dt))
        if data.shape[0] != n:
            raise RuntimeError(f"stack: the simulator recorded {data.shape[0]} of {n} control periods")
    t, x = data[:, 1], data[:, 2:18]
    traj = make_trajectory(scenario_from_dict(doc, "case"))
    ref = np.array([traj.sample(tk)[0:3] for tk in t]).reshape(-1, 3)
    return t, x, ref


def run_task(task: dict) -> dict:
    """Fly one task (:func:`make_tasks`) and return its row: ids, inputs, metrics, wall time, worker."""
    from controller.scenario import scenario_from_dict

    wall0 = time.perf_counter()
    try:
        scenario = scenario_from_dict(task["doc"], "case")
        if task["mode"] == "stack":
            t, x, ref = fly_stack(task["doc"], task["controller"], task["duration"], env=task.get("environment"))
        else:
            t, x, ref = _fly_inprocess(scenario, task["controller"], task["duration"], task.get("environment"))
        m = flight_metrics(t, x[:, 0:3], ref, x[:, 6:9], scenario.t0, task["window"], _criteria(task["criteria"]),
                           actuators=x[:, 12:16])
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as e:  # a non-finite command, an overflow
        m = failed_metrics(f"diverged: {type(e).__name__}: {e}", math.nan)
    except Exception as e:  # noqa: BLE001 - any other failure is this flight's row, not the campaign's end
        m = failed_metrics(f"error: {type(e).__name__}: {e}", math.nan)
    return _row(task, m, time.perf_counter() - wall0)


def _row(task: dict, metrics: dict, wall: float, worker: str | None = None) -> dict:
    row = {"key": task["key"], "case_key": task["case_key"], "case": task["case"], "seed": task["seed"],
           "controller": task["controller"]}
    row.update(task["inputs"])
    row.update(metrics)
    row["wall_s"] = wall
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}" if worker is None else worker
    return row


def failed_row(task: dict, reason: str) -> dict:
    """The row of a task that produced no result at all (e.g. its workers kept dying)."""
    return _row(task, failed_metrics(reason), math.nan, worker="")
