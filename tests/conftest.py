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
