"""sitl.campaign.task: keys, one flight in process, the same flight through the three processes, a
diverged flight as a failed row."""

from __future__ import annotations

import dataclasses
import math

import pytest

from sitl.campaign.spec import load_spec, spec_from_dict
from sitl.campaign.task import make_tasks, run_task
from tests.campaign_harness import QUICK


def test_tasks_are_paired_and_keyed_by_their_inputs():
    spec = load_spec(QUICK)
    tasks = make_tasks(spec, 3)
    assert [(t["case"], t["controller"]) for t in tasks[:5]] == [
        (0, "wang_su_paper"), (0, "wang_su_repaired"), (0, "se3"), (0, "backstepping"), (1, "wang_su_paper")]
    assert len({t["case_key"] for t in tasks}) == 3 and len({t["key"] for t in tasks}) == 12
    assert len({t["case_key"] for t in tasks[:4]}) == 1  # every controller flies the same case
    assert all(t["inputs"] == tasks[0]["inputs"] for t in tasks[:4])
    again = make_tasks(load_spec(QUICK), 3)
    assert [t["key"] for t in again] == [t["key"] for t in tasks]  # same spec, same keys
    other = make_tasks(dataclasses.replace(spec, duration=12.0), 3)
    assert not {t["key"] for t in other} & {t["key"] for t in tasks}
    stack = make_tasks(spec, 3, mode="stack")
    assert [t["case_key"] for t in stack] == [t["case_key"] for t in tasks]
    assert not {t["key"] for t in stack} & {t["key"] for t in tasks}


def test_every_case_of_the_paper_envelope_has_its_own_key():
    spec = load_spec(QUICK.parent / "paper-envelope.toml")
    tasks = make_tasks(spec)
    assert len({t["case_key"] for t in tasks}) == spec.cases == 1000
    assert len({t["key"] for t in tasks}) == len(tasks) == 4000


def test_diverged_flight_is_a_failed_row():
    spec = spec_from_dict({"cases": 1, "duration": 2.0, "rms_window_start": 1.0, "controllers": ["wang_su_repaired"],
                           "inputs": {"dist_scale": 1e200}})
    row = run_task(make_tasks(spec)[0])
    assert row["finite"] is False and row["passed"] is False
    assert row["reason"].startswith("diverged: ValueError: non-finite actuator command")
    assert math.isnan(row["rms_w"]) and row["wall_s"] > 0


@pytest.mark.timeout(240)
def test_stack_flight_equals_the_inprocess_flight():
    """Every input of the quick spec goes through the scenario file to the simulator and controller processes."""
    spec = dataclasses.replace(load_spec(QUICK), duration=3.0, rms_window_start=1.0)
    a = run_task(make_tasks(spec, 1, ["wang_su_repaired"])[0])
    b = run_task(make_tasks(spec, 1, ["wang_su_repaired"], mode="stack")[0])
    assert a["finite"] and b["finite"]
    for k in a:
        if k not in ("key", "wall_s", "worker"):
            assert a[k] == b[k] or (a[k] != a[k] and b[k] != b[k]), k  # bit for bit (NaN = NaN)


def test_any_other_failure_is_an_error_row():
    from sitl.campaign.task import failed_row

    spec = spec_from_dict({"cases": 1, "duration": 2.0, "rms_window_start": 1.0, "controllers": ["se3"]})
    task = dict(make_tasks(spec)[0], controller="no_such_controller")
    row = run_task(task)
    assert row["passed"] is False and row["reason"] == "error: KeyError: 'no_such_controller'"
    lost = failed_row(task, "error: KilledWorker: x")
    assert lost["reason"] == "error: KilledWorker: x" and lost["worker"] == "" and math.isnan(lost["wall_s"])
    assert set(lost) == set(row)


ENV_SPEC = {"cases": 2, "seed": 4, "duration": 2.0, "rms_window_start": 1.0, "controllers": ["wang_su_repaired"],
            "environment": {"estimator": "ekf", "sensors": True, "wind": "moderate", "wind_mean_ned": [-5.0, 0.0, 0.0]}}


def test_environment_flies_on_the_ekf_in_wind_the_same_for_the_same_seed():
    spec = spec_from_dict(ENV_SPEC)
    tasks = make_tasks(spec)
    assert [t["environment"]["noise_seed"] for t in tasks] == [t["environment"]["noise_seed"] for t in make_tasks(spec)]
    assert tasks[0]["environment"]["noise_seed"] != tasks[1]["environment"]["noise_seed"]  # a seed per case
    truth = make_tasks(spec_from_dict({k: v for k, v in ENV_SPEC.items() if k != "environment"}))
    assert tasks[0]["key"] != truth[0]["key"] and "environment" not in truth[0] or not truth[0]["environment"]
    a, b, c = run_task(tasks[0]), run_task(tasks[0]), run_task(truth[0])
    vol = ("wall_s", "worker")
    assert {k: v for k, v in a.items() if k not in vol} == {k: v for k, v in b.items() if k not in vol}
    assert a["finite"] and a["rms_w"] != c["rms_w"]
    assert a["torque_rate_rms_w"] > c["torque_rate_rms_w"]  # sensor noise through the EKF reaches the actuators
    other = make_tasks(spec_from_dict(dict(ENV_SPEC, seed=5)))
    assert other[0]["environment"]["noise_seed"] != tasks[0]["environment"]["noise_seed"]
