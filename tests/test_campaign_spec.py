"""sitl.campaign.spec: the shipped specs load; every bad spec is one line naming the field, exit 2,
before anything runs."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest

from sitl.campaign import cli
from sitl.campaign.spec import SpecError, load_spec
from sitl.runtime.process import child_env
from tests.campaign_harness import QUICK, ROOT

GOOD = """
cases = 4
seed = 1
duration = 12.0
[inputs]
m0_ratio = { dist = "uniform", low = 0.7, high = 1.3 }
"""


def test_shipped_specs_load():
    env_spec = load_spec(ROOT / "campaigns" / "paper-envelope.toml")
    assert env_spec.cases == 1000 and env_spec.duration == 100.0 and env_spec.rms_window_start == 10.0
    assert env_spec.controllers == ("wang_su_paper", "wang_su_repaired", "se3", "backstepping")
    lo, hi = env_spec.values["m0_ratio"].min(), env_spec.values["m0_ratio"].max()
    assert 0.7 <= lo < 0.71 and 1.29 < hi <= 1.3  # a Latin hypercube fills the range
    assert np.abs(env_spec.values["init_err_e"]).max() <= 3.0
    hs = load_spec(ROOT / "campaigns" / "hover-step.toml")
    assert hs.scenario_doc["trajectory"]["radius"] == 0.0 and hs.design == "sobol"
    q = load_spec(QUICK)
    assert q.cases == 40 and q.duration <= 20 and "init_yaw_deg" not in q.sampled_inputs
    assert set(q.values["torque_gain"]) <= {0.9, 1.0, 1.1}


def _write(tmp_path, text, name="spec.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


BAD = [
    ('[inputs]\nm0_ratio = { dist = "gauss", mean = 1, std = 0.1 }',
     "inputs.m0_ratio: unknown distribution 'gauss' (fixed, uniform, normal, loguniform, choice)"),
    ('[inputs]\nmass_ratio = 1.0', "inputs.mass_ratio: unknown input (known: m0_ratio,"),
    ('[inputs]\nm0_ratio = { dist = "uniform", low = 1.3, high = 0.7 }', "inputs.m0_ratio: uniform: low must be below high"),
    ('[inputs]\nm0_ratio = { dist = "uniform", low = -0.5, high = 1.3 }', "inputs.m0_ratio: can give -0.5, outside (0, inf)"),
    ('[inputs]\nm0_ratio = { dist = "uniform", low = 0.7 }', "inputs.m0_ratio: uniform needs high"),
    ('[inputs]\nm0_ratio = { dist = "uniform", low = 0.7, high = 1.3, mean = 1 }', "inputs.m0_ratio: uniform: unknown parameter mean"),
    ('[inputs]\nm0_ratio = { dist = "normal", mean = 1.0, std = 0.0 }', "inputs.m0_ratio: normal: std must be positive"),
    ('[inputs]\nm0_ratio = { dist = "normal", mean = 1.0, std = 5.0 }', "inputs.m0_ratio: sampled -"),
    ('[inputs]\ndist_scale = { dist = "loguniform", low = 0.0, high = 2.0 }', "inputs.dist_scale: loguniform: low must be positive"),
    ('[inputs]\ntorque_gain = { dist = "choice", values = [] }', "inputs.torque_gain: choice: values must be a non-empty list"),
    ('[inputs]\nm0_ratio = "one"', "inputs.m0_ratio: value: expected a finite number, got 'one'"),
    ('design = "grid"', "design: unknown design 'grid' (random, lhs, sobol)"),
    ('cases = 0', "cases: must be at least 1, got 0"),
    ('cases = "many"', "cases: expected int, got 'many'"),
    ('controllers = ["pid"]', "controllers[0]: unknown controller 'pid' (scenario paper: wang_su_paper,"),
    ('controllers = ["se3", "se3"]', "controllers[1]: controller 'se3' is listed twice"),
    ('controllers = [{ name = "soft", from = "pid" }]', "controllers[0].from: unknown controller 'pid'"),
    ('controllers = [{ name = "se3", gains = { kx = "high" } }]', "controllers[0].gains.kx: expected int or float"),
    ('controllers = [{ name = "se3", gains = { k_x = 1.0 } }]', "controllers[0]: se3: unknown SE3Gains fields ['k_x']"),
    ('controllers = [{ name = "se3", gain = 1.0 }]', "controllers[0].gain: unknown field"),
    ('[inputs.gains.pid]\nkx = 1.0', "inputs.gains.pid: not a controller of this campaign"),
    ('[inputs.gains.se3]\nk_x = { dist = "uniform", low = 1.0, high = 2.0 }', "inputs.gains.se3: se3: unknown SE3Gains"),
    ('[inputs.gains.se3]\nkx = { dist = "uniform", low = -1.0, high = 2.0 }', "inputs.gains.se3.kx: can give -1"),
    ('scenario = "nowhere"', "scenario: no scenario 'nowhere'"),
    ('duration = -1.0', "duration: must be positive"),
    ('duration = 10.0001', "duration: must be a whole number of control periods"),
    ('rms_window_start = 15.0', "rms_window_start: must be in [0, duration = 12) s, got 15"),
    ('[criteria]\nrms_max = -1.0', "criteria.rms_max: must be positive, got -1"),
    ('[criteria]\ntilt = 60', "criteria.tilt: unknown field"),
    ('[run]\nbatch = 0', "run.batch: must be at least 1, got 0"),
    ('colour = "red"', "colour: unknown field"),
    ('[override.trajectory]\nradiuss = 0.0', "override.trajectory.radiuss: not in the scenario"),
    ('[override]\ntrajectory = 1.0', "override.trajectory: a table (it is one in the scenario)"),
    ('[override.simulation]\nplant_dt = 0.0015', "override: control_dt must be a whole multiple of plant_dt"),
    ('cases = [', "not TOML"),
]


def _bad_doc(fragment: str) -> str:
    lines = [ln for ln in GOOD.strip().splitlines()]
    key = fragment.split("=")[0].strip()
    if fragment.startswith("["):
        table = fragment.splitlines()[0]
        if table in lines:
            lines = lines[:lines.index(table)]
        return "\n".join(lines) + "\n" + fragment + "\n"
    lines = [ln for ln in lines if ln.split("=")[0].strip() != key]
    return fragment + "\n" + "\n".join(lines) + "\n"


@pytest.mark.parametrize("fragment,expected", BAD, ids=[b[1].split(":")[0] + f"-{i}" for i, b in enumerate(BAD)])
def test_bad_spec_is_one_line_naming_the_field(tmp_path, capsys, fragment, expected):
    p = _write(tmp_path, _bad_doc(fragment))
    out = tmp_path / "out"
    assert cli.main([str(p), "--out", str(out), "--serial"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith(f"campaign: {p}: {expected}"), err
    assert not out.exists()  # nothing ran, nothing written


def test_good_spec_has_the_sampled_values():
    from sitl.campaign.spec import spec_from_dict

    s = spec_from_dict({"cases": 5, "seed": 3, "inputs": {"m0_ratio": {"dist": "uniform", "low": 0.8, "high": 1.2},
                                                          "wind_n": 2.0}})
    assert s.sampled_inputs == ["m0_ratio"] and s.values["wind_n"].tolist() == [2.0] * 5
    assert s.duration == 100.0 and s.rms_window_start == 10.0  # the scenario's
    with pytest.raises(SpecError) as e:
        spec_from_dict({"cases": 5, "inputs": {"init_roll_deg": 95.0}}, "x.toml")
    assert str(e.value).startswith("x.toml: inputs.init_roll_deg: can give 95 deg, outside (-90, 90)")


def test_command_line_exit_status_2_quickly(tmp_path):
    p = _write(tmp_path, _bad_doc(BAD[0][0]))
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "sitl.cli", "campaign", str(p), "--out", str(tmp_path / "o")],
                       env=child_env(), cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr == f"campaign: {p}: {BAD[0][1]}\n"
    assert time.monotonic() - t0 < 30
    assert not (tmp_path / "o").exists()


def test_bad_command_line_values(tmp_path, capsys):
    p = _write(tmp_path, GOOD)
    assert cli.main([str(p), "--cases", "5", "--serial"]) == 2
    assert "--cases 5: between 1 and the spec's 4" in capsys.readouterr().err
    assert cli.main([str(p), "--controllers", "se3,pid", "--serial"]) == 2
    assert "--controllers: pid is not in the spec" in capsys.readouterr().err
    assert cli.main([str(tmp_path / "missing.toml")]) == 2
    assert "missing.toml: No such file or directory" in capsys.readouterr().err


def test_presets_and_gain_inputs():
    from controller.scenario import make_controller, scenario_from_dict
    from sitl.campaign.spec import spec_from_dict
    from sitl.campaign.task import make_tasks

    s = spec_from_dict({
        "cases": 3, "duration": 12.0,
        "controllers": ["wang_su_paper", {"name": "wang_su_repaired", "gains": {"k2": 4.0}},
                        {"name": "se3_soft", "from": "se3", "label": "SE(3), soft", "gains": {"kx": 8.0}}],
        "inputs": {"gains": {"wang_su_repaired": {"k_a1": {"dist": "uniform", "low": 1.0, "high": 2.0}}}},
    })
    assert s.controllers == ("wang_su_paper", "wang_su_repaired", "se3_soft")
    assert s.sampled_inputs == ["gains.wang_su_repaired.k_a1"]
    task = make_tasks(s, 1)[1]
    sc = scenario_from_dict(task["doc"], "case")
    rep = make_controller(sc, "wang_su_repaired", 0).gains
    prt = make_controller(sc, "wang_su_paper", 0).gains
    assert rep.k2 == 4.0 and rep.k_a1 == task["inputs"]["gains.wang_su_repaired.k_a1"] and 1.0 <= rep.k_a1 < 2.0
    assert prt.k2 == 3.5 and prt.k_a1 == 1.5  # the printed law kept the table the two shared
    assert make_controller(sc, "se3_soft", 0).gains.kx == 8.0 and sc.controller("se3_soft").label == "SE(3), soft"
    assert make_controller(sc, "se3", 0).gains.kx == 16.0  # the original is still there (the stack finds both)


@pytest.mark.parametrize("env,field,text", [
    ({"estimator": "kalman"}, "environment.estimator", "unknown estimator 'kalman'"),
    ({"estimator": "ekf", "sensors": False}, "environment.sensors", "flies on the sensors"),
    ({"wind": "gale"}, "environment.wind", "unknown turbulence 'gale'"),
    ({"wind_mean_ned": [1.0, 2.0]}, "environment.wind_mean_ned", "three finite numbers"),
    ({"gusts": 1}, "environment.gusts", "unknown field"),
])
def test_bad_environment_is_one_line(env, field, text):
    from sitl.campaign.spec import SpecError, spec_from_dict

    with pytest.raises(SpecError) as e:
        spec_from_dict({"cases": 1, "environment": env}, "s.toml")
    assert str(e.value).startswith(f"s.toml: {field}: ") and text in str(e.value)


def test_a_phased_disturbance_in_wind_is_refused():
    from sitl.campaign.spec import SpecError, spec_from_dict

    with pytest.raises(SpecError, match="inputs.dist_phase_sin: a phased disturbance cannot be flown in wind"):
        spec_from_dict({"cases": 1, "environment": {"wind": "light"},
                        "inputs": {"dist_phase_sin": {"dist": "uniform", "low": 0.0, "high": 1.0}}}, "s.toml")
