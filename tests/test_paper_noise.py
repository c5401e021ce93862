"""sitl.paper_noise: ``vtol-sitl paper --noise`` runs, prints and writes the bandwidth-vs-noise study."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from sitl.paper_noise import W0_VALUES, W1_VALUES, run_noise_one

ROOT = Path(__file__).resolve().parents[1]


def test_one_run_on_truth_and_on_the_ekf():
    a = run_noise_one("paper", "wang_su_repaired", 0, {"w0_xy": 20.0, "w0_z": 20.0}, False, 1, 12.0)
    b = run_noise_one("paper", "wang_su_repaired", 0, {"w0_xy": 20.0, "w0_z": 20.0}, True, 1, 12.0)
    assert a["w0"] == b["w0"] == 20.0 and a["finite"] and b["finite"]
    assert "estimate_rms" in b and "estimate_rms" not in a
    assert all(0 < x < 0.3 for x in b["window"]) and b["window"] != a["window"]


def test_the_command_writes_table_figures_and_json(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    js = tmp_path / "noise.json"
    r = subprocess.run([sys.executable, "-m", "sitl.cli", "paper", "--noise", "--duration", "11", "--controllers",
                        "wang_su_repaired,se3", "--out", str(tmp_path), "--json", str(js)], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "EKF on PX4 sensor noise" in r.stdout and "NEES" in r.stdout and "Dryden" in r.stdout
    doc = json.loads(js.read_text())
    n_repaired = 2 * (len(W0_VALUES) + len(W1_VALUES) - 1)
    assert len(doc["runs"]) == n_repaired + 2  # and SE(3) on both
    assert doc["ekf"]["nees_bounds"][0] < doc["ekf"]["nees_mean"] and doc["dryden"]["eso_error_rms"]
    assert (tmp_path / "noise_trade.png").stat().st_size > 0 and (tmp_path / "eso_dryden.png").stat().st_size > 0
