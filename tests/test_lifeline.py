"""A stack's child ends when its launcher dies, even when its own stop hangs and both cores are busy."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

from controller.transport.lifeline import PARENT_ENV, watch_parent
from sitl.runtime.process import child_env

# A launcher that starts one child through ManagedProcess, prints the child's pid, and sleeps. The child
# ignores SIGTERM (a handler that never runs) and its graceful stop blocks for ever: only the lifeline's
# hard exit can end it.
_CHILD = textwrap.dedent("""
    import signal, threading, time
    from controller.transport.lifeline import watch_parent
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    life = watch_parent(grace_s=1.0)
    life.on_orphan = threading.Event().wait  # a teardown stuck for ever
    print("ready", flush=True)
    time.sleep(600)
""")
_LAUNCHER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from sitl.runtime.process import ManagedProcess
    p = ManagedProcess("child", [sys.executable, "-c", {child!r}], Path({log!r}))
    p.start()
    print(p.pid, flush=True)
    time.sleep(600)
""")


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _wait_log(path, text: str, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and text in path.read_text():
            return
        time.sleep(0.1)
    raise AssertionError(f"{path}: no {text!r} after {timeout} s: {path.read_text() if path.exists() else ''}")


def test_no_launcher_named_no_watch(monkeypatch):
    monkeypatch.delenv(PARENT_ENV, raising=False)
    assert watch_parent() is None


def test_a_child_names_its_launcher(tmp_path):
    from sitl.runtime.process import ManagedProcess

    out = tmp_path / "env.log"
    p = ManagedProcess("env", [sys.executable, "-c", f"import os; print(os.environ[{PARENT_ENV!r}])"], out,
                       env=child_env())
    p.start()
    p.proc.wait(60)
    assert out.read_text().strip() == str(os.getpid())


def test_a_child_whose_stop_hangs_exits_after_its_launcher_is_killed(tmp_path, busy_cores):
    log = tmp_path / "child.log"
    launcher = subprocess.Popen([sys.executable, "-c", _LAUNCHER.format(child=_CHILD, log=str(log))],
                                env=child_env(), stdout=subprocess.PIPE, text=True)
    pid = None
    try:
        pid = int(launcher.stdout.readline())
        _wait_log(log, "ready")
        os.kill(pid, signal.SIGTERM)  # ignored by the child: it must still be there
        time.sleep(0.5)
        assert _alive(pid)
        launcher.kill()
        launcher.wait(10)
        deadline = time.monotonic() + 20.0  # GRACE_S 1 s here, with both cores busy
        while _alive(pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _alive(pid), "the child outlived its launcher"
    finally:
        if launcher.poll() is None:
            launcher.kill()
        if pid is not None and _alive(pid):
            os.kill(pid, signal.SIGKILL)
