"""sitl.campaign.cli (``vtol-sitl campaign``): resume after SIGINT and after SIGKILL gives exactly one
row per task; the report files; --stack through the three processes; --fresh and --report-only."""

from __future__ import annotations

import os
import re
import signal

import pyarrow.parquet as pq
import pytest

from sitl import cli as top
from sitl.campaign.results import ResultStore
from tests.campaign_harness import QUICK, campaign, reference_rows, rows, run_campaign_cli, session_pids, \
    stop_session, wait_for_rows

pytestmark = pytest.mark.timeout(900)  # minutes on a loaded 2-core machine; seconds on an idle one
CASES = 20
N = CASES * 4


def _flown(stdout_md: str) -> tuple[int, int]:
    m = re.search(r"Flights this run: (\d+) flown, (\d+) already in the table", stdout_md)
    return int(m.group(1)), int(m.group(2))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["SIGINT", "SIGKILL"])
def test_resume_after_the_campaign_is_stopped(tmp_path, sig):
    """SIGINT as a Ctrl-C sends it: to the whole process group (workers too), the campaign started with
    SIGINT ignored as ``cmd &`` starts it; SIGKILL to the campaign alone."""
    out = tmp_path / "out"
    p = campaign(QUICK, "--out", out, "--workers", "2", "--cases", CASES, "--no-plots",
                 sigint_ignored=sig == signal.SIGINT)
    try:
        wait_for_rows(out)
        if sig == signal.SIGINT:
            os.killpg(p.pid, signal.SIGINT)
        else:
            p.send_signal(sig)
        _, err = p.communicate(timeout=300)
        left = stop_session(p)  # the local cluster's workers end with the campaign, SIGKILL or not
    finally:
        stop_session(p)
    assert left == [] and session_pids(p.pid) == []
    if sig == signal.SIGINT:
        assert p.returncode == 130
        assert re.search(rf"campaign: interrupted: \d+ of {N} rows in .*; run the same command again to resume", err)
    else:
        assert p.returncode == -signal.SIGKILL
    have = len(ResultStore(out).keys())
    assert 0 < have < N
    r = run_campaign_cli(QUICK, "--out", out, "--workers", "2", "--cases", CASES, "--no-plots")
    assert r.returncode == 0, r.stderr
    flown, skipped = _flown((out / "summary.md").read_text())
    assert skipped == have and flown + skipped == N  # nothing flown twice
    t = pq.read_table(out / "results.parquet")
    assert t.num_rows == N and len(set(t.column("key").to_pylist())) == N  # exactly one row per task
    assert rows(out / "results.parquet") == reference_rows()[:N]
    assert ResultStore(out).read().num_rows == N and len(ResultStore(out).parts()) == 1  # compacted


def test_report_files_fresh_and_report_only(tmp_path, capsys):
    out = tmp_path / "out"
    r = run_campaign_cli(QUICK, "--out", out, "--workers", "2", "--cases", "6")
    assert r.returncode == 0, r.stderr
    for f in ("results.parquet", "summary.md", "campaign.json", "rms_by_controller.png", "pass_fail.png",
              "sensitivity.png"):
        assert (out / f).stat().st_size > 100, f
    assert "Wang-Su (repaired)" in r.stdout and "most influential inputs" in r.stdout
    md = (out / "summary.md").read_text()
    assert "| Wang-Su (repaired) | 6 |" in md and "## Sensitivity" in md
    before = rows(out / "results.parquet")
    # the report again from the rows, through the top-level command: nothing is flown
    assert top.main(["campaign", str(QUICK), "--out", str(out), "--cases", "6", "--report-only", "--no-plots"]) == 0
    assert "Wang-Su (repaired)" in capsys.readouterr().out
    assert rows(out / "results.parquet") == before
    assert _flown((out / "summary.md").read_text()) == (0, 0)
    # --fresh flies everything again (serially here): same numbers
    assert top.main(["campaign", str(QUICK), "--out", str(out), "--cases", "2", "--fresh", "--serial",
                     "--no-plots"]) == 0
    assert _flown((out / "summary.md").read_text()) == (8, 0)
    assert rows(out / "results.parquet") == before[:8]


def test_a_second_campaign_on_a_folder_in_use_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    with ResultStore(out).lock():  # as a running campaign holds it
        assert top.main(["campaign", str(QUICK), "--out", str(out), "--cases", "1", "--serial", "--fresh"]) == 2
        assert f"being written by another campaign (pid {os.getpid()})" in capsys.readouterr().err
    assert not (out / "rows").exists()  # nothing flown, nothing deleted


def test_stack_campaign_through_the_three_processes(tmp_path):
    out = tmp_path / "out"
    spec = tmp_path / "tiny.toml"
    spec.write_text(QUICK.read_text().replace("duration = 15.0", "duration = 2.0")
                    .replace("rms_window_start = 10.0", "rms_window_start = 1.0"))
    r = run_campaign_cli(spec, "--out", out, "--workers", "2", "--cases", "1", "--controllers", "wang_su_repaired,se3",
                     "--stack", "--no-plots")
    assert r.returncode == 0, r.stderr
    assert "2 flights of 2 s (stack)" in r.stdout
    stack = rows(out / "results.parquet")
    r = run_campaign_cli(spec, "--out", tmp_path / "inproc", "--serial", "--cases", "1", "--controllers",
                     "wang_su_repaired,se3", "--no-plots")
    assert r.returncode == 0, r.stderr
    inproc = rows(tmp_path / "inproc" / "results.parquet")
    assert [row[1:] for row in stack] == [row[1:] for row in inproc]  # all but the key (it names the path)
    assert pq.read_table(out / "results.parquet").column("finite").to_pylist() == [True, True]


def test_help_through_vtol_sitl(capsys):
    with pytest.raises(SystemExit) as e:
        top.main(["campaign", "--help"])
    assert e.value.code == 0
    assert "--scheduler" in capsys.readouterr().out
