"""sitl.pytest_plugin: a user's test file outside the repository, serially and under pytest-xdist (-n 2).

The test file below is what a user writes: only the plugin's fixture and
marker and the public API. It runs in a pytest of its own (a subprocess, in a
temporary folder) with the plugin loaded as the ``pytest11`` entry point
loads it.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from user_tests import FAILING_TEST, USER_TESTS

ROOT = Path(__file__).resolve().parents[1]

def _pytest(folder: Path, out: Path, *args: str, timeout: float = 1200) -> tuple[subprocess.CompletedProcess, float]:
    env = dict(os.environ, PYTHONPATH=str(ROOT), VTOL_TEST_OUT=str(out))
    # as the entry point loads it when the package is installed; `-p` when it is only on the path
    plugin = [] if _entry_point_installed() else ["-p", "sitl.pytest_plugin"]
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *plugin,
                        f"--basetemp={folder / 'basetemp'}", *args], cwd=folder, env=env, capture_output=True,
                       text=True, timeout=timeout)
    return r, time.monotonic() - t0


def _entry_point_installed() -> bool:
    from importlib.metadata import entry_points

    return any(ep.value == "sitl.pytest_plugin" for ep in entry_points(group="pytest11"))


@pytest.mark.slow
def test_user_tests_pass_serially_and_with_xdist_alike(tmp_path):
    (tmp_path / "test_user.py").write_text(USER_TESTS)
    results = {}
    for label, extra in (("serial", []), ("-n 2", ["-n", "2"])):
        out = tmp_path / label.replace(" ", "")
        out.mkdir()
        r, wall = _pytest(tmp_path, out, "test_user.py", *extra)
        assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
        assert "4 passed" in r.stdout
        results[label] = ({p.stem: json.loads(p.read_text()) for p in out.glob("*.json")}, wall)
    serial, parallel = results["serial"][0], results["-n 2"][0]
    assert len(serial) == len(parallel) == 4
    for name in serial:  # side by side, no crosstalk: each flight is the one it is alone
        assert serial[name]["digest"] == parallel[name]["digest"], name
        assert not Path(serial[name]["folder"]).exists()  # a passing test's folder is removed
    assert len({p["prefix"] for p in parallel.values()}) == 4
    print(f"4 flight tests: serial {results['serial'][1]:.1f} s, pytest -n 2 {results['-n 2'][1]:.1f} s wall "
          f"(ratio {results['serial'][1] / results['-n 2'][1]:.2f})")


@pytest.mark.slow
def test_a_failing_test_reports_its_artifacts(tmp_path):
    (tmp_path / "test_fails.py").write_text(FAILING_TEST)
    r, _ = _pytest(tmp_path, tmp_path, "test_fails.py", f"--junitxml={tmp_path / 'junit.xml'}")
    assert r.returncode == 1, r.stdout[-3000:] + r.stderr[-3000:]
    assert "fails on purpose" in r.stdout and "vtol-sitl artifacts" in r.stdout
    paths = dict.fromkeys(("tlog", "record", "ulog", "plots", "logs"), 0)
    for kind, path in re.findall(r"^(tlog|record|ulog|plots|logs): (\S+)$", r.stdout, re.M):
        assert Path(path).is_file() and Path(path).stat().st_size > 0, path
        paths[kind] += 1
    assert paths == {"tlog": 2, "record": 1, "ulog": 1, "plots": 3, "logs": 3}, r.stdout[-3000:]
    assert "vtol_artifacts" in (tmp_path / "junit.xml").read_text()


def test_bad_vtol_speed_is_a_usage_error(tmp_path):
    (tmp_path / "test_none.py").write_text("def test_nothing(vtol_vehicle):\n    pass\n")
    r, _ = _pytest(tmp_path, tmp_path, "test_none.py", "--vtol-speed", "fast", timeout=120)
    assert r.returncode == 4 and "--vtol-speed 'fast': a number >= 0, or 'step'" in r.stderr
