"""sitl.tune.cli (``vtol-sitl tune``): a tiny study in a plain loop leaves its trials table, the gains file
of its chosen trial (taken by the rest of the product), its figures; a folder with a study is refused
without --resume, another spec's study with it; --trials extends a study."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from controller.gains_file import check_gains, read_gains_file
from controller.scenario import load_scenario
from sitl.tune.cli import main
from tests.tune_harness import TINY, tiny_spec

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow  # a whole (tiny) study: tens of seconds when the machine is loaded


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    d = tmp_path_factory.mktemp("tune-cli")
    assert main([str(tiny_spec(d)), "--serial", "--output", str(d / "out")]) == 0
    return d


def test_outputs(study, capsys):
    out = study / "out"
    t = pq.read_table(out / "trials.parquet").to_pylist()
    assert [r["number"] for r in t] == list(range(8))
    assert t[0]["wang_su_repaired.w0_z"] == 10.0 and t[0]["wang_su_repaired.k2"] == 3.5  # the paper's gains first
    assert all(5.0 <= r["wang_su_repaired.w0_z"] <= 40.0 and 0.01 <= r["wang_su_repaired.k2"] <= 50.0 for r in t)
    assert {"p50_rms_w", "mean_torque_rate_rms_w", "constraint_p50_torque_rate_rms_w", "feasible", "pareto",
            "keys", "state"} <= set(t[0])
    done = [r for r in t if r["state"] == "COMPLETE"]
    assert all(len(r["keys"].split(",")) == 3 for r in done)  # one row per case
    summary = json.loads((out / "tune.json").read_text())
    chosen = summary["chosen"]
    front = [r for r in t if r["pareto"]]
    assert front and chosen["number"] == min(front, key=lambda r: r["p50_rms_w"])["number"]
    g = read_gains_file(out / "gains.toml")
    check_gains(load_scenario("paper"), g, "gains.toml")  # what fly, up, campaign and Vehicle accept
    best = next(r for r in t if r["number"] == chosen["number"])
    assert g == {"wang_su_repaired": {"w0_z": best["wang_su_repaired.w0_z"], "k2": best["wang_su_repaired.k2"]}}
    assert (out / "pareto.png").stat().st_size > 10_000


def test_refused_without_resume_and_with_another_spec(study, capsys):
    out = study / "out"
    assert main([str(study / "tiny.toml"), "--serial", "--output", str(out)]) == 2
    assert "already holds study 'tiny' (8 trials): --resume" in capsys.readouterr().err
    other = study / "other"
    other.mkdir(exist_ok=True)
    spec = tiny_spec(other, TINY.replace("seed = 3", "seed = 4"))
    assert main([str(spec), "--serial", "--output", str(out), "--resume"]) == 2
    assert "holds study 'tiny' of another spec" in capsys.readouterr().err


def test_resume_extends_the_study(study, capsys):
    out = study / "out"
    before = pq.read_table(out / "trials.parquet").to_pylist()
    assert main([str(study / "tiny.toml"), "--serial", "--output", str(out), "--resume", "--trials", "10"]) == 0
    text = capsys.readouterr().out
    assert "trials 8-9 of 10" in text and "this run: 2 told" in text
    after = pq.read_table(out / "trials.parquet").to_pylist()
    assert len(after) == 10
    strip = lambda r: {k: v for k, v in r.items() if k != "pareto"}  # noqa: E731 - the front may move
    assert [strip(r) for r in after[:8]] == [strip(r) for r in before]


def test_help_through_vtol_sitl():
    r = subprocess.run([sys.executable, "-m", "sitl.cli", "tune", "--help"], capture_output=True, text=True,
                       cwd=ROOT, timeout=120)
    assert r.returncode == 0 and "--resume" in r.stdout and "--scheduler" in r.stdout
    r = subprocess.run([sys.executable, "-m", "sitl.cli", "--help"], capture_output=True, text=True, cwd=ROOT,
                       timeout=120)
    assert "tune" in r.stdout
