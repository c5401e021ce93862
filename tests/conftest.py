"""Test-session setup shared by every module."""

import atexit
import os
import shutil
import subprocess
import sys
import tempfile

import pytest

# The vehicle speaks MAVLink 2 only. pymavlink picks its framing from this variable when a dialect is
# first loaded, so set it before any test module imports pymavlink (else the order of imports decides).
os.environ["MAVLINK20"] = "1"

# The per-user state folder (zenoh credential, signing clocks) of every process a test starts without
# --state-dir or --zenoh-credential: a fresh one for this test session, not the user's.
_STATE = tempfile.mkdtemp(prefix="vtol-sitl-state-")
os.environ["XDG_STATE_HOME"] = _STATE
atexit.register(shutil.rmtree, _STATE, True)


def pytest_collection_modifyitems(config, items):
    """Soak tests are deselected unless the ``-m`` expression names them (``-m soak``)."""
    if "soak" in (config.option.markexpr or ""):
        return
    kept = [item for item in items if item.get_closest_marker("soak") is None]
    if len(kept) != len(items):
        config.hook.pytest_deselected(items=[item for item in items if item.get_closest_marker("soak")])
        items[:] = kept


@pytest.fixture
def busy_cores():
    """Both cores spinning in other processes while the test runs."""
    spin = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    yield
    for p in spin:
        p.kill()
        p.wait()
