"""Real processes for the tuner's tests: ``vtol-sitl tune`` on a tiny spec, and its trials compared."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq

from sitl.runtime.process import child_env
from tests.campaign_harness import ROOT, stop_session

# A few trials of a few short cases of the paper scenario (true state): seconds per study.
TINY = """
name = "tiny"
scenario = "paper"
controllers = ["wang_su_repaired"]
cases = 3
seed = 5
duration = 2.0
rms_window_start = 1.0

[inputs]
m0_ratio = { dist = "uniform", low = 0.8, high = 1.2 }
init_err_n = { dist = "uniform", low = -0.5, high = 0.5 }

[tune]
trials = 8
parallel = 2
seed = 3
startup_trials = 3

[tune.params.wang_su_repaired]
w0_z = { low = 5.0, high = 40.0 }
k2 = {}

[[tune.objectives]]
metric = "rms_w"
stat = "p50"

[[tune.objectives]]
metric = "torque_rate_rms_w"
stat = "mean"

[[tune.constraints]]
metric = "torque_rate_rms_w"
stat = "p50"
max_vs_defaults = 1.5

[tune.prune]
pruner = "median"
startup_trials = 2
warmup_cases = 1
"""


def tiny_spec(folder: Path, text: str = TINY) -> Path:
    p = Path(folder) / "tiny.toml"
    p.write_text(text)
    return p


def tune(*args, **kw) -> subprocess.Popen:
    """``python -m sitl.cli tune ARGS`` in its own session, output to pipes (line-buffered text)."""
    return subprocess.Popen([sys.executable, "-m", "sitl.cli", "tune", *map(str, args)], env=child_env(), cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, bufsize=1,
                            start_new_session=True, **kw)


def run_tune(*args, timeout: float = 600) -> subprocess.CompletedProcess:
    p = tune(*args)
    try:
        out, err = p.communicate(timeout=timeout)
    finally:
        stop_session(p)
    return subprocess.CompletedProcess(p.args, p.returncode, out, err)


def wait_for_line(p: subprocess.Popen, prefix: str, seen: list[str]) -> None:
    """Read ``p``'s stdout until a line starting with ``prefix`` (lines read go to ``seen``)."""
    for line in p.stdout:
        seen.append(line)
        if line.startswith(prefix):
            return
    raise AssertionError(f"no line {prefix!r}; got {''.join(seen)}")


def trials(out: Path) -> list[tuple]:
    """``trials.parquet`` as comparable tuples (NaN as None)."""
    t = pq.read_table(Path(out) / "trials.parquet")
    data = [t.column(c).to_pylist() for c in t.column_names]
    fix = [[None if isinstance(v, float) and math.isnan(v) else v for v in col] for col in data]
    return list(zip(*fix))
