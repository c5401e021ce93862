"""sitl.cli: the vtol-sitl command's dispatch and its one-line errors."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from pathlib import Path

import pytest

from link.mission.files import MissionFileError, read_mission
from sitl import cli

ROOT = Path(__file__).resolve().parents[1]


def run_cli(*args, cwd=None, timeout=60):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "sitl.cli", *args], cwd=cwd or ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


def test_help_lists_every_command():
    r = run_cli("--help")
    assert r.returncode == 0
    for word in ("mission", "paper", "up", "fly"):
        assert word in r.stdout


def test_no_command_is_a_usage_error():
    r = run_cli()
    assert r.returncode == 2 and "usage: vtol-sitl" in r.stdout


def test_mission_spiral_from_the_command_line(tmp_path):
    r = run_cli("mission", "spiral", "--turns", "1", "--output", str(tmp_path / "one"))
    assert r.returncode == 0, r.stderr
    assert len(read_mission(tmp_path / "one.waypoints").items) == 16 + 3
    assert read_mission(tmp_path / "one.plan").items == read_mission(tmp_path / "one.waypoints").items


@pytest.mark.parametrize(
    "args, text",
    [
        (["mission", "spiral", "--altitude", "1"], "at least 3 m above home"),
        (["mission", "spiral", "--home", "1,2"], "expected LAT,LON,ALT"),
        (["mission", "spiral", "--output", "/no/such/dir/x"], "no such directory"),
        (["mission"], "say which"),
        (["fly", "missions/spiral-short.waypoints", "--json", "README.md/x.json"], "cannot create its folder"),
    ],
)
def test_user_errors_are_one_line_and_exit_2(args, text):
    r = run_cli(*args)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert text in last and last.startswith("vtol-sitl")


def test_user_error_text_maps_known_errors_and_not_bugs():
    assert cli.user_error_text(MissionFileError("bad item")) == "bad item"
    assert "no such file" in cli.user_error_text(FileNotFoundError(errno.ENOENT, "x", "m.plan"))
    assert "in use" in cli.user_error_text(OSError(errno.EADDRINUSE, "Address already in use"))
    assert cli.user_error_text(ZeroDivisionError()) is None
    assert cli.user_error_text(OSError(errno.EIO, "I/O error")) is None


def test_main_returns_2_in_process(capsys):
    assert cli.main(["mission", "spiral", "--radius", "-1"]) == 2
    err = capsys.readouterr().err
    assert err.strip() == "vtol-sitl: error: radius -1.0 m must be positive"
