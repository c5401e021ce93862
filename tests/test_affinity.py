"""controller.transport.affinity: the loop's thread pinned, zenoh's own threads left on every core."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from controller.transport.ports import free_tcp_port

ROOT = Path(__file__).resolve().parents[1]

def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}


def _affinities(pid: int) -> dict[str, list[list[int]]]:
    threads: dict[str, list[list[int]]] = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        name = Path(f"/proc/{pid}/task/{tid}/comm").read_text().strip()
        threads.setdefault(name, []).append(sorted(os.sched_getaffinity(int(tid))))
    return threads


@pytest.mark.parametrize("module", ["controller", "sitl"])
def test_cpu_pins_the_loop_and_leaves_zenoh_threads_on_every_core(module, tmp_path):
    cores = sorted(os.sched_getaffinity(0))
    core = cores[-1]
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    args = ["--listen", ep] if module == "sitl" else ["--connect", ep, "--scenario", "paper"]
    p = subprocess.Popen([sys.executable, "-m", module, "--cpu", str(core), "--vehicle", f"aff{os.getpid()}",
                          "--state-dir", str(tmp_path), "-q", *args], env=_env(), cwd=ROOT,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60.0
        while True:  # until its zenoh session is open (its runtime threads exist) and the loop is pinned
            assert p.poll() is None, p.stderr.read()
            threads = _affinities(p.pid)
            if any(n != "python" for n in threads) and [core] in threads.get("python", []):
                break
            assert time.monotonic() < deadline, threads
            time.sleep(0.1)
        time.sleep(0.5)
        threads = _affinities(p.pid)
    finally:
        p.kill()
        p.wait()
    zenoh_threads = {n: a for n, a in threads.items() if n != "python"}
    assert all(a == cores for affs in zenoh_threads.values() for a in affs), zenoh_threads
    assert [core] in threads["python"], threads  # the main thread and the loop's


def test_a_core_the_machine_does_not_have_is_one_clear_error():
    n = os.cpu_count() or 1
    for module in ("controller", "sitl"):
        r = subprocess.run([sys.executable, "-m", module, "--cpu", str(n + 3)], env=_env(), cwd=ROOT,
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 2, (module, r.stderr)
        assert f"--cpu {n + 3}: this machine has cores 0..{n - 1}" in r.stderr, (module, r.stderr)
