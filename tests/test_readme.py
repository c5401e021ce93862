"""The README's front door: the main-job command runs as written, CI runs the test command, the CI example runs.

The README shows the example test file and the GitHub Actions job of
``docs/examples/`` (the manual includes the same files); they are checked to be
the same text, and the slow test runs the example as the job does. Every
``vtol-sitl`` and ``python -m`` command the README and the manual give names a
command that exists, with options it takes. The parameter table moved to the
manual, where ``tests/test_docs.py`` checks it.
"""

import contextlib
import io
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
EXAMPLES = ROOT / "docs" / "examples"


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
    assert max(data["rms_m"]) < 0.3  # flown on the EKF with PX4's sensor noise (fly's default)
    for name in ("record.parquet", "gcs.tlog", "vehicle.tlog", "summary.json", "path.png", "errors.png", "eso.png"):
        assert (out / name).stat().st_size > 0, name


def _fenced(lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", README, re.S | re.M)


def test_the_readme_shows_the_example_test_file_and_job_as_they_are():
    assert (EXAMPLES / "test_my_flights.py").read_text() in _fenced("python")
    assert (EXAMPLES / "flights.yml").read_text() in _fenced("yaml")


def _job_steps() -> list[str]:
    job = yaml.safe_load((EXAMPLES / "flights.yml").read_text())
    return [step["run"] for step in job["jobs"]["flights"]["steps"] if "run" in step]


def test_the_github_actions_job_installs_what_it_runs_and_runs_the_example():
    install, run = _job_steps()
    assert install.startswith("python -m pip install ./vtol-sitl ") and "pytest-xdist" in install.split()
    assert run.startswith("python -m pytest -n 2 tests/test_my_flights.py ")  # -n needs pytest-xdist


@pytest.mark.slow
def test_the_example_test_file_passes_as_the_github_actions_job_runs_it(tmp_path):
    (tmp_path / "tests").mkdir()
    shutil.copy(EXAMPLES / "test_my_flights.py", tmp_path / "tests" / "test_my_flights.py")
    run = _job_steps()[1].split()
    assert run[:3] == ["python", "-m", "pytest"]
    proc = subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", *run[3:]], cwd=tmp_path,
                          capture_output=True, text=True, timeout=1800)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "3 passed" in out, out[-4000:]
    assert (tmp_path / "flights.xml").is_file()


# ------------------------------------------------------------------ every command given exists
def _pages() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


_COMMAND = re.compile(r"(vtol-sitl(?: [a-z][a-z-]*)?(?: spiral)?|python -m (?:sitl|controller|link)(?![\w.]))(.*)")


def _commands() -> dict[str, set[str]]:
    """Every command the pages give (in code spans and sh blocks): its words -> the options given with it."""
    out: dict[str, set[str]] = {}
    for page in _pages():
        text = page.read_text()
        lines = [ln for blk in re.findall(r"^```(?:sh|bash)\n(.*?)^```", text, re.S | re.M) for ln in blk.splitlines()]
        lines += re.findall(r"(?<!`)`([^`\n]+)`(?!`)", text)
        for ln in lines:
            for m in _COMMAND.finditer(ln.split(" #")[0]):
                opts = {re.split(r"[=\]\[|,)]", w.strip("[(\\"))[0] for w in m.group(2).split() if w.lstrip("[(").startswith("--")}
                out.setdefault(m.group(1), set()).update(o for o in opts if o)
    return out


def _help(words: str) -> str:
    """The --help text of a command the pages give."""
    if words.startswith("python -m "):
        import importlib

        module = {"sitl": "sitl.runtime.server", "controller": "controller.__main__", "link": "link.__main__"}
        main, argv = importlib.import_module(module[words.split()[-1]]).main, ["--help"]
    else:
        from sitl.cli import main

        argv = words.split()[1:] + ["--help"]
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), pytest.raises(SystemExit):
        main(argv)
    return buf.getvalue()


def test_every_command_the_pages_give_exists_with_the_options_given():
    from sitl.cli import FORWARDED

    commands = _commands()
    assert "vtol-sitl up" in commands and "vtol-sitl fly" in commands
    subcommands = {" ".join(("vtol-sitl",) + words) for words in FORWARDED}
    bad = []
    for words, opts in sorted(commands.items()):
        if words == "vtol-sitl" or words == "vtol-sitl mission":
            continue  # the bare command and the group: their subcommands are checked
        if words.startswith("vtol-sitl") and words not in subcommands:
            bad.append(f"{words}: no such command")
            continue
        text = _help(words)
        bad += [f"{words} {o}: not an option" for o in sorted(opts) if not re.search(rf"(?<![\w-]){re.escape(o)}\b", text)]
    assert bad == []
