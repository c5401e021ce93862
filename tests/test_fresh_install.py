"""A user's flight tests against the package installed from a fresh clone into a fresh venv.

Nothing of this checkout is on the path: the venv has no system packages,
the package is installed (not editable) from a ``git clone`` of this
repository with pytest, and the user's files live in a folder of their own.
The plugin comes in through its ``pytest11`` entry point.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from user_tests import FAILING_TEST

ROOT = Path(__file__).resolve().parents[1]

USER_TEST = '''
from sitl.api import SpiralMissionSpec, landed, spiral_mission
import pytest

SHORT = spiral_mission(SpiralMissionSpec(radius=2.0, period=12.0, turns=0.5, samples_per_turn=8))


@pytest.mark.vtol(mission=SHORT)
def test_short_spiral_lands_on_track(vtol_vehicle):
    vtol_vehicle.upload_mission()
    vtol_vehicle.start_mission()
    vtol_vehicle.run_until(landed, sim_timeout=120)
    fig = vtol_vehicle.figures()
    assert fig.landed and fig.items_reached == len(SHORT.items)
    assert max(fig.rms_m) < 0.05
'''


@pytest.mark.slow
def test_a_user_test_file_passes_against_a_fresh_clone_in_a_fresh_venv(tmp_path):
    if not (ROOT / ".git").exists():
        pytest.fail("this test clones the repository: run it from a git checkout")
    clone, venv, user = tmp_path / "clone", tmp_path / "venv", tmp_path / "user"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True, timeout=120)
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    t0 = time.monotonic()
    r = subprocess.run([str(py), "-m", "pip", "install", "-q", str(clone), "pytest"], capture_output=True,
                       text=True, timeout=1800)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    install_s = time.monotonic() - t0
    shutil.rmtree(clone)  # the installed package is all there is
    user.mkdir()
    (user / "test_user.py").write_text(USER_TEST)
    (user / "test_fails.py").write_text(FAILING_TEST)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    r = subprocess.run([str(py), "-m", "pytest", "-q", "-p", "no:cacheprovider", f"--basetemp={tmp_path / 'bt'}"],
                       cwd=user, env=env, capture_output=True, text=True, timeout=1200)
    out = r.stdout + r.stderr
    assert "1 failed, 1 passed" in out, out[-4000:]
    assert "fails on purpose" in out and "vtol-sitl artifacts" in out
    paths = re.findall(r"^(?:tlog|record|plots|logs): (\S+)$", r.stdout, re.M)
    assert paths and all(Path(p).is_file() for p in paths), out[-3000:]
    where = subprocess.run([str(py), "-c", "import sitl; print(sitl.__file__)"], capture_output=True, text=True,
                           cwd=user, env=env)
    assert where.stdout.startswith(str(venv)), where.stdout  # the installed copy, not this checkout
    print(f"fresh venv: install {install_s:.0f} s, the user's two tests {r.stdout.strip().splitlines()[-1]}")
