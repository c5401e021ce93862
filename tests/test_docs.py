"""The manual stays true: it builds, every path and name it gives exists, its tables are the code's, no history.

The checks are ``sitl.docs`` (``python -m sitl.docs --check``); each is also
shown failing on a scratch copy of the repository with one thing broken.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import pytest

from sitl.docs import check, tables

ROOT = Path(__file__).resolve().parents[1]
PX4_PAGE = ROOT / "docs" / "px4-compatibility.md"


@pytest.fixture
def scratch(tmp_path) -> Path:
    """A copy of the repository's files (no .git, no run outputs), to break on purpose."""
    dst = tmp_path / "repo"
    shutil.copytree(ROOT, dst, ignore=shutil.ignore_patterns(".git", "out", "site", "__pycache__", "*.egg-info",
                                                               ".pytest_cache", ".hypothesis", "*.tlog"))
    return dst


def _append(path: Path, text: str) -> int:
    """Append ``text`` to ``path``; the line number it starts on."""
    old = path.read_text()
    path.write_text(old + "\n" + text + "\n")
    return old.count("\n") + 2


# ------------------------------------------------------------------ the site
def test_the_site_builds_with_every_link_and_reference_resolved(tmp_path):
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    site = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--quiet", "--site-dir", str(site)],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    api = (site / "reference" / "api" / "index.html").read_text()
    for name in ("run_until", "upload_mission", "figures", "Fleet", "ConditionTimeout", "landed"):
        assert name in api, f"the API reference lacks {name}"
    assert "vtol_vehicle" in (site / "reference" / "pytest-plugin" / "index.html").read_text()
    assert "upload_plan" in (site / "reference" / "ground-station" / "index.html").read_text()
    assert "rms_window_start" in (site / "reference" / "campaign-spec" / "index.html").read_text()
    assert "Keep a Changelog" in (site / "changelog" / "index.html").read_text()


def test_every_page_is_in_the_nav():
    nav = (ROOT / "mkdocs.yml").read_text()
    pages = {str(p.relative_to(ROOT / "docs")) for p in (ROOT / "docs").rglob("*.md")}
    assert pages, "no pages"
    assert [p for p in sorted(pages) if f" {p}" not in nav] == []


# ------------------------------------------------------------------ paths and names
def test_every_path_and_python_name_the_pages_give_exists():
    assert [str(f) for f in check.missing_paths(ROOT) + check.missing_names(ROOT)] == []


def test_a_broken_path_link_or_name_is_reported_with_its_page_and_line(scratch):
    assert check.missing_paths(scratch) == [] and check.missing_names(scratch) == []  # the copy is sound
    page = scratch / "docs" / "px4-compatibility.md"
    line = _append(page, "The modes are in `controller/autopilot/modes/no_such_mode.py`.")
    link_line = _append(page, "See [the old page](no-such-page.md) and ![a plot](paper/no-such.png).")
    name_line = _append(page, "Call `sitl.api.Vehicle.no_such_method` or `link.gcs.NoSuchStation`.")
    readme_line = _append(scratch / "README.md", "Run `sitl/rigid_body.py` as before.")
    found = {str(f) for f in check.missing_paths(scratch) + check.missing_names(scratch)}
    assert found == {
        f"docs/px4-compatibility.md:{line}: `controller/autopilot/modes/no_such_mode.py`: "
        "no such file or folder in the repository",
        f"docs/px4-compatibility.md:{link_line}: link to no-such-page.md: no such file",
        f"docs/px4-compatibility.md:{link_line}: link to paper/no-such.png: no such file",
        f"docs/px4-compatibility.md:{name_line}: `sitl.api.Vehicle.no_such_method`: sitl.api.Vehicle has no "
        "'no_such_method'",
        f"docs/px4-compatibility.md:{name_line}: `link.gcs.NoSuchStation`: link.gcs has no 'NoSuchStation'",
        f"README.md:{readme_line}: `sitl/rigid_body.py`: no such file or folder in the repository",
    }
    r = subprocess.run([sys.executable, "-m", "sitl.docs", "--check", "--root", str(scratch)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and "no_such_mode.py" in r.stdout, r.stdout + r.stderr


def test_templates_run_outputs_and_other_packages_are_not_taken_for_repository_paths(scratch):
    _append(scratch / "docs" / "logs.md", "`controller/scenarios/NAME.toml`, `vtol/<id>/state`, `out/paper-spiral/`, "
                                          "`~/.mavproxy/signing.keys`, `tests/test_*.py`, `numpy.linalg.norm`.")
    assert check.missing_paths(scratch) == [] and check.missing_names(scratch) == []
    _append(scratch / "docs" / "logs.md", "`tests/test_nothing_*.py`")
    assert [f.what for f in check.missing_paths(scratch)] == [
        "`tests/test_nothing_*.py`: no such file or folder in the repository"]


# ------------------------------------------------------------------ generated tables
def test_the_generated_tables_are_what_the_code_declares():
    assert [str(s) for s in tables.regenerate(ROOT, write=False)] == []


def test_a_stale_table_is_found_and_rewritten(scratch):
    page = scratch / "docs" / "px4-compatibility.md"
    page.write_text(page.read_text().replace("| `NAV_ACC_RAD` | 2 |", "| `NAV_ACC_RAD` | 3 |"))
    assert [str(s.path) for s in tables.regenerate(scratch, write=False)] == ["docs/px4-compatibility.md"]
    assert [str(s.path) for s in tables.regenerate(scratch)] == ["docs/px4-compatibility.md"]
    assert "| `NAV_ACC_RAD` | 2 |" in page.read_text() and tables.regenerate(scratch, write=False) == []


def test_a_marker_without_its_end_or_with_no_table_is_an_error():
    with pytest.raises(tables.GeneratedBlockError, match="without its END"):
        tables.render("<!-- BEGIN GENERATED parameters-flight: x -->\n| a |\n", "page.md")
    with pytest.raises(tables.GeneratedBlockError, match="no generated table 'transition'"):
        tables.render("<!-- BEGIN GENERATED transition -->\n<!-- END GENERATED transition -->\n", "page.md")


def _declared():
    from controller.autopilot.settings import FlightSettings
    from controller.laws.backstepping import BacksteppingGains
    from controller.laws.se3 import SE3Gains
    from controller.laws.wang_su import WangSuGains
    from controller.params import param_table
    from sitl.physics.battery import BatterySettings
    from sitl.sensors.failures import FailureSettings

    for cls in (FlightSettings, BatterySettings, FailureSettings, WangSuGains, SE3Gains, BacksteppingGains):
        defaults = {f.name: f.default for f in fields(cls)}
        for spec in param_table(cls):
            yield spec, defaults[spec.field]


def test_the_manual_lists_every_parameter_with_its_default_unit_and_range():
    text = PX4_PAGE.read_text()
    for spec, default in _declared():
        row = f"| `{spec.name}` | {default:g} | {spec.unit} | "
        assert text.count(row) == 1, f"{spec.name}: {text.count(row)} rows"


def test_the_manual_lists_every_mission_item_the_vehicle_accepts():
    from link.mission.mapping import KIND_OF_COMMAND, command_name

    text = PX4_PAGE.read_text()
    assert [c for c in map(command_name, KIND_OF_COMMAND) if f"`{c}`" not in text] == []


def test_a_default_stated_in_prose_is_the_declared_one(scratch):
    assert check.wrong_defaults(ROOT) == []
    line = _append(scratch / "docs" / "tuning.md", "With `NAV_RCL_ACT` (2) and `COM_RC_LOSS_T` (0.5 s).")
    assert [str(f) for f in check.wrong_defaults(scratch)] == [
        f"docs/tuning.md:{line}: `NAV_RCL_ACT` (2): its default is 1"]


# ------------------------------------------------------------------ no history, no issue numbers
def test_no_page_speaks_of_issue_numbers_or_of_how_the_work_was_organised():
    assert [str(f) for f in check.history_words(ROOT)] == []


def test_issue_numbers_and_such_words_are_found(scratch):
    page = scratch / "CHANGELOG.md"
    line = _append(page, "Fixed in issue 13 (#14) by a helper, as this session measured; a zenoh session is fine.")
    found = [(f.line, f.what.split(":")[0]) for f in check.history_words(scratch)]
    assert found == [(line, "'issue 13'"), (line, "'#14'"), (line, "'helper'"), (line, "'session'")]


def test_the_transition_table_is_generated_on_its_page_and_the_px4_page_points_to_it():
    """docs/transitions.md holds the table generated from controller/autopilot/transitions.py; the PX4 page links it."""
    text = PX4_PAGE.read_text()
    assert "(transitions.md)" in text
    page = (ROOT / "docs" / "transitions.md").read_text()
    assert "<!-- BEGIN GENERATED transitions" in page
    from controller.autopilot.transitions import markdown

    assert markdown() in page