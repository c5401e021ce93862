"""A stack's child ends when its launcher does: the launcher watched by pid, the end certain.

The launcher (:mod:`sitl.runtime.process`) names itself in the child's
environment (:data:`PARENT_ENV`). :func:`watch_parent` starts a daemon thread
that looks every :data:`PERIOD_S` whether the child's parent is still that
process; once it is not (the launcher died, even by SIGKILL, and the child was
re-parented), the child stops as on SIGTERM (``on_orphan``, once one is set)
and, whatever that stop does, exits :data:`GRACE_S` later with
:data:`EXIT_ORPHAN` (``os._exit``: a teardown blocked in zenoh or a signal
handler that never runs cannot keep it alive). The kernel's
``PR_SET_PDEATHSIG`` is not enough alone: it fires when the *thread* that
started the child ends, and a handler runs only when the main thread gets back
to Python.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from typing import Callable

__all__ = ["PARENT_ENV", "GRACE_S", "PERIOD_S", "EXIT_ORPHAN", "Lifeline", "watch_parent"]

PARENT_ENV = "VTOL_SITL_PARENT_PID"  # the launcher's pid, set in each child's environment
GRACE_S = 3.0  # s from the launcher's end to the child's certain exit
PERIOD_S = 0.2  # s between looks at the parent
EXIT_ORPHAN = 7  # the exit status of a child whose launcher died

log = logging.getLogger("controller.transport.lifeline")


class Lifeline:
    """The watch on the launcher; set :attr:`on_orphan` to the process's own graceful stop."""

    def __init__(self, parent_pid: int, grace_s: float, period_s: float) -> None:
        self.parent_pid = parent_pid
        self.grace_s = grace_s
        self.on_orphan: Callable[[], None] | None = None  # None: exit at once
        self._thread = threading.Thread(target=self._watch, args=(period_s,), name="lifeline", daemon=True)
        self._thread.start()

    def _watch(self, period_s: float) -> None:
        while os.getppid() == self.parent_pid:
            time.sleep(period_s)
        stop = self.on_orphan
        log.warning("launcher (pid %d) gone: stopping, exit in %.1f s at the latest", self.parent_pid, self.grace_s)
        if stop is not None:
            threading.Thread(target=stop, name="lifeline-stop", daemon=True).start()
            time.sleep(self.grace_s)
        os._exit(EXIT_ORPHAN)


def watch_parent(*, grace_s: float = GRACE_S, period_s: float = PERIOD_S) -> Lifeline | None:
    """Watch the launcher named in :data:`PARENT_ENV` (module docstring); None when no launcher is named."""
    pid = os.environ.get(PARENT_ENV, "")
    if not pid.isdigit():
        return None
    return Lifeline(int(pid), grace_s, period_s)
