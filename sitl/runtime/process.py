"""One child process of a stack: started in its own session with its log, watched, stopped SIGTERM then SIGKILL.

Each child runs in its own session so a Ctrl-C in the terminal reaches only
the launcher; it ends when the launcher dies, even by SIGKILL: named the
launcher's pid in its environment, it watches for it
(:mod:`controller.transport.lifeline`), and on Linux it also gets SIGTERM
from the kernel (``PR_SET_PDEATHSIG``; a child forked after its launcher
died exits before it runs). Its output goes to a log file whose last lines are quoted when it
dies (:meth:`ManagedProcess.why`). :func:`child_env` is the environment every
child gets: this checkout first on ``PYTHONPATH``, unbuffered output.
"""

from __future__ import annotations

import functools
import os
import signal
import subprocess
import sys
from pathlib import Path

from controller.transport.lifeline import PARENT_ENV

from sitl.runtime.errors import LaunchError

__all__ = ["ManagedProcess", "child_env", "STOP_GRACE_S"]

STOP_GRACE_S = 5.0  # s from SIGTERM to SIGKILL


def child_env(extra: dict | None = None) -> dict:
    """This environment for a child: this checkout first on PYTHONPATH, unbuffered output."""
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.setdefault("PYTHONUNBUFFERED", "1")
    env.update(extra or {})
    return env


def _die_with_parent(parent_pid: int) -> None:
    """In the child before exec (Linux): SIGTERM when the launcher dies; exit now if it died already."""
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
        except Exception:
            pass
    if os.getppid() != parent_pid:  # the launcher died between the fork and the prctl
        os._exit(1)


class ManagedProcess:
    """A child process with its output in a log file, stopped by SIGTERM then SIGKILL."""

    def __init__(self, name: str, argv: list[str], log_path: Path, env: dict | None = None,
                 cwd: str | None = None) -> None:
        self.name = name
        self.argv = list(argv)
        self.log_path = Path(log_path)
        self.env = env
        self.cwd = cwd
        self.proc: subprocess.Popen | None = None
        self.stopping = False

    def start(self) -> None:
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        log = open(self.log_path, "wb")
        me = os.getpid()
        env = dict(os.environ if self.env is None else self.env, **{PARENT_ENV: str(me)})
        try:
            self.proc = subprocess.Popen(
                self.argv, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                env=env, cwd=self.cwd, start_new_session=True, preexec_fn=functools.partial(_die_with_parent, me),
            )
        except OSError as exc:
            raise LaunchError(f"cannot start {self.name} ({self.argv[0]}): {exc.strerror or exc}") from exc
        finally:
            log.close()

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc is not None else None

    @property
    def returncode(self) -> int | None:
        return None if self.proc is None else self.proc.poll()

    @property
    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def tail(self, lines: int = 8) -> list[str]:
        """The last ``lines`` non-empty lines of its output."""
        try:
            text = self.log_path.read_bytes()[-16384:].decode("utf-8", "replace")
        except OSError:
            return []
        return [ln for ln in text.splitlines() if ln.strip()][-lines:]

    def why(self) -> str:
        """One line: how it ended and the last thing it said."""
        rc = self.returncode
        if rc is None:
            how = "is running"
        elif rc < 0:
            try:
                how = f"was killed by {signal.Signals(-rc).name}"
            except ValueError:
                how = f"was killed by signal {-rc}"
        else:
            how = f"exited with status {rc}"
        last = self.tail(1)
        said = f": {last[-1].strip()}" if last else ""
        return f"{self.name} (pid {self.pid}) {how}{said}"

    def signal(self, sig: int) -> None:
        if self.alive:
            try:
                os.kill(self.proc.pid, sig)  # this child only, by its pid
            except ProcessLookupError:
                pass

    def stop(self, grace: float = STOP_GRACE_S) -> int | None:
        """SIGTERM, wait up to ``grace`` s, then SIGKILL; returns the exit status."""
        if self.proc is None:
            return None
        self.stopping = True
        if self.alive:
            self.signal(signal.SIGTERM)
            try:
                self.proc.wait(grace)
            except subprocess.TimeoutExpired:
                self.signal(signal.SIGKILL)
                self.proc.wait(5.0)
        return self.proc.returncode
