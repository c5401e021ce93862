"""Test-session setup shared by every module."""

import atexit
import os
import shutil
import tempfile

# The vehicle speaks MAVLink 2 only. pymavlink picks its framing from this variable when a dialect is
# first loaded, so set it before any test module imports pymavlink (else the order of imports decides).
os.environ["MAVLINK20"] = "1"

# The per-user state folder (zenoh credential, signing clocks) of every process a test starts without
# --state-dir or --zenoh-credential: a fresh one for this test session, not the user's.
_STATE = tempfile.mkdtemp(prefix="vtol-sitl-state-")
os.environ["XDG_STATE_HOME"] = _STATE
atexit.register(shutil.rmtree, _STATE, True)


def pytest_collection_modifyitems(config, items):
    """Soak tests (``-m soak``, long generated runs) run only when the marker expression names them."""
    if "soak" in (config.getoption("markexpr", "") or ""):
        return
    kept = [it for it in items if it.get_closest_marker("soak") is None]
    if len(kept) != len(items):
        config.hook.pytest_deselected(items=[it for it in items if it.get_closest_marker("soak") is not None])
        items[:] = kept
