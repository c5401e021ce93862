"""The default home: where a vehicle starts and its local NED frame is anchored unless told otherwise.

PX4 SITL's default home (Zurich, ``PX4_HOME_LAT`` / ``PX4_HOME_LON`` /
``PX4_HOME_ALT``), the one fact every process starts from: the MAVLink
adapter's NED origin (:mod:`link.geodesy`), the simulator's sensors (the
magnetic field there, the barometer's altitude at down = 0:
:mod:`sitl.sensors.suite`), the EKF's predicted field
(:mod:`controller.estimation.ekf`) and the air density of the wind's drag
(:mod:`sitl.physics.factory`). Here, where the controller, the simulator and
the adapter can all import it.
"""

from __future__ import annotations

__all__ = ["DEFAULT_HOME", "DEFAULT_HOME_TEXT"]

#: (deg, deg, m above mean sea level): latitude, longitude, altitude.
DEFAULT_HOME = (47.397742, 8.545594, 488.0)
#: The same as ``--home`` takes it: ``"LAT,LON,ALT"``.
DEFAULT_HOME_TEXT = ",".join(f"{v:g}" for v in DEFAULT_HOME)
