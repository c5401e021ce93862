"""Local NED about home <-> WGS-84 latitude, longitude and altitude, for the MAVLink side.

The conversion lives in :mod:`controller.math.geodesy` (the controller's flight
log gives positions as latitude and longitude too); this module is its name on
the MAVLink side.
"""

from __future__ import annotations

from controller.math.geodesy import Home, HomeError
from controller.model.home import DEFAULT_HOME

__all__ = ["Home", "HomeError", "DEFAULT_HOME"]
