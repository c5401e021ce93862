"""sitl.tune.spec: a bad tune spec is one line naming the field, exit status 2, before anything runs
(no output folder, no study); the shipped spec loads."""

from __future__ import annotations

from pathlib import Path

import pytest

from sitl.campaign.spec import SpecError
from sitl.tune.cli import main
from sitl.tune.spec import load_tune_spec
from tests.tune_harness import TINY

ROOT = Path(__file__).resolve().parents[1]


def _bad(tmp_path, capsys, old: str, new: str) -> str:
    assert old in TINY, old
    spec = tmp_path / "bad.toml"
    spec.write_text(TINY.replace(old, new))
    out = tmp_path / "out"
    assert main([str(spec), "--output", str(out), "--serial"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert not out.exists()  # nothing ran
    return err


@pytest.mark.parametrize("old,new,field,text", [
    ("k2 = {}", "k9 = {}", "tune.params.wang_su_repaired.k9", "not a declared parameter of wang_su_repaired"),
    ("w0_z = { low = 5.0, high = 40.0 }", "w0_z = { low = 5.0, high = 500.0 }", "tune.params.wang_su_repaired.w0_z",
     "outside its declared bounds [0.5, 200] rad/s"),
    ("w0_z = { low = 5.0, high = 40.0 }", "w0_z = { low = 0.1, high = 40.0 }", "tune.params.wang_su_repaired.w0_z",
     "outside its declared bounds"),
    ('metric = "rms_w"', 'metric = "rms_q"', "tune.objectives[0].metric", "is not a column of the campaign's rows"),
    ('metric = "torque_rate_rms_w"\nstat = "p50"', 'metric = "torque_rms"\nstat = "p50"',
     "tune.constraints[0].metric", "is not a column"),
    ('stat = "mean"', 'stat = "average"', "tune.objectives[1].stat", "unknown statistic 'average'"),
    ("[tune.params.wang_su_repaired]", "[tune.params.se3]", "tune.params.se3", "not a controller of this campaign"),
    ("trials = 8", 'trials = 8\nsampler = "cmaes"', "tune.sampler", "unknown sampler 'cmaes'"),
    ('pruner = "median"', 'pruner = "hyperband"', "tune.prune.pruner", "unknown pruner 'hyperband'"),
    ("k2 = {}", "k2 = { log = true, low = 0.0 }", "tune.params.wang_su_repaired.k2", "outside its declared bounds"),
    ("max_vs_defaults = 1.5", "max_vs_defaults = 1.5\nbound = 2", "tune.constraints[0].bound", "unknown field"),
    ("trials = 8", "trials = 8\nworkers = 3", "tune.workers", "unknown field"),
    ("cases = 3", "cases = 0", "cases", "must be at least 1"),
    ("trials = 8", "trials = 8\nstart_from_defaults = false", "tune.constraints[0].max_vs_defaults",
     "needs start_from_defaults = true"),
])
def test_bad_spec_is_one_line_naming_the_field(tmp_path, capsys, old, new, field, text):
    err = _bad(tmp_path, capsys, old, new)
    assert err.startswith(f"tune: {tmp_path / 'bad.toml'}: {field}: "), err
    assert text in err, err


def test_a_log_scale_needs_a_positive_low(tmp_path, capsys):
    from sitl.tune.spec import tune_spec_from_dict
    import tomllib

    d = tomllib.loads(TINY.replace("[tune.params.wang_su_repaired]", "[tune.params.wang_su_repaired]\nthrust_lag = { log = true }"))
    with pytest.raises(SpecError, match=r"tune.params.wang_su_repaired.thrust_lag: a log scale needs low > 0"):
        tune_spec_from_dict(d, "x.toml")


def test_no_tune_table(tmp_path, capsys):
    spec = tmp_path / "c.toml"
    spec.write_text(TINY.split("[tune]")[0])
    assert main([str(spec), "--output", str(tmp_path / "o")]) == 2
    assert "tune: missing: a [tune] table" in capsys.readouterr().err


def test_shipped_spec_loads_with_declared_scales():
    t = load_tune_spec(ROOT / "campaigns" / "tune-paper.toml")
    assert t.controllers == ("wang_su_repaired",)
    assert t.campaign.environment == {"estimator": "ekf", "sensors": True, "wind": "moderate",
                                      "wind_mean_ned": [-5.0, 0.0, 0.0]}
    by = {p.field: p for p in t.params}
    assert {"w0_xy", "w0_z", "w1"} <= set(by) and all(p.log for p in t.params)  # declared log=True
    assert by["w0_z"].default == 10.0 and by["k2"].default == 3.5  # the paper's gains (paper.toml)
    assert [o.name for o in t.objectives] == ["p95_rms_w", "p50_torque_rate_rms_w"]


def test_digest_ignores_the_number_of_trials_only():
    import tomllib

    from sitl.tune.spec import tune_spec_from_dict

    a = tune_spec_from_dict(tomllib.loads(TINY), "a")
    b = tune_spec_from_dict(tomllib.loads(TINY.replace("trials = 8", "trials = 20")), "a")
    c = tune_spec_from_dict(tomllib.loads(TINY.replace("seed = 3", "seed = 4")), "a")
    assert a.digest() == b.digest() != c.digest()
