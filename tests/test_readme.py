"""The README's front door: the main-job command runs as written, and CI runs the test command."""

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _command(marker: str) -> str:
    m = re.search(rf"<!-- {marker}:.*?-->\s*```sh\n(.+?)\n```", README, re.S)
    assert m, f"README has no {marker} block"
    return m.group(1).strip()


def test_ci_runs_the_readme_test_command():
    assert _command("test-command") in (ROOT / ".ci" / "run").read_text()


@pytest.mark.slow
def test_main_job_command_as_written(tmp_path):
    cmd = _command("main-job")
    out = ROOT / "out" / "paper-spiral"
    summary = ROOT / "out" / "paper-spiral.json"
    # As on a clean clone: no out/ folder (a developer's own out/ is put back afterwards).
    kept = tmp_path / "out-kept"
    if (ROOT / "out").exists():
        shutil.move(ROOT / "out", kept)
    try:
        _run_main_job(cmd, out, summary, tmp_path)
    finally:
        if kept.exists():
            shutil.rmtree(ROOT / "out", ignore_errors=True)
            shutil.move(kept, ROOT / "out")


def _run_main_job(cmd: str, out: Path, summary: Path, tmp_path: Path) -> None:
    # A clean environment: this interpreter first on PATH, a scratch HOME, nothing else inherited.
    env = {"PATH": f"{Path(sys.executable).parent}:/usr/local/bin:/usr/bin:/bin", "HOME": str(tmp_path),
           "LANG": "C.UTF-8"}
    proc = subprocess.run(["bash", "-c", cmd], cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "landed: 35/35 items reached" in proc.stdout
    data = json.loads(summary.read_text())
    assert data["landed"] is True and data["items_reached"] == data["items"] == 35
    assert max(data["rms_m"]) < 0.3  # flown on the EKF with PX4's sensor noise (fly's default, issue 14)
    for name in ("record.parquet", "gcs.tlog", "vehicle.tlog", "summary.json", "path.png", "errors.png", "eso.png"):
        assert (out / name).stat().st_size > 0, name


def test_the_readme_lists_every_vehicle_parameter_with_its_default():
    from controller.autopilot.settings import FlightSettings
    from controller.params import param_table
    from sitl.physics.battery import BatterySettings

    for cls in (FlightSettings, BatterySettings):
        for spec in param_table(cls):
            default = getattr(cls(), spec.field)
            assert re.search(rf"\| `{spec.name}` \| {default:g} \|", README), spec.name
