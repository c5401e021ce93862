"""The Earth's magnetic field at the home position: the tilted dipole of IGRF-13 (epoch 2020).

The simulated magnetometer measures this field; the estimator predicts it
from the same function, as an autopilot predicts the field from the World
Magnetic Model at its GPS position. Only the degree-1 (dipole) Gauss
coefficients are used, so the field is smooth and simple but not the real
one: at the default home (Zurich, :mod:`controller.model.home`) the dipole gives
0.49 gauss, inclination 66 deg, declination -14 deg (the WMM says 0.48 gauss,
64 deg, +3 deg). Geodetic latitude is used as geocentric latitude and the
altitude is neglected (both change the field by well under 1 %).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["G10", "G11", "H11", "dipole_field_ned", "declination_inclination"]

# IGRF-13, epoch 2020.0, nT
G10 = -29404.8
G11 = -1450.9
H11 = 4652.5
_NT_PER_GAUSS = 1e5


def dipole_field_ned(lat_deg: float, lon_deg: float) -> np.ndarray:
    """The field (gauss) in the local NED frame at latitude ``lat_deg``, longitude ``lon_deg`` (deg)."""
    if not (math.isfinite(lat_deg) and math.isfinite(lon_deg) and -90.0 <= lat_deg <= 90.0):
        raise ValueError(f"latitude {lat_deg!r} / longitude {lon_deg!r}: not a position on Earth")
    theta = math.radians(90.0 - lat_deg)  # colatitude
    phi = math.radians(lon_deg)
    ct, st = math.cos(theta), math.sin(theta)
    e = G11 * math.cos(phi) + H11 * math.sin(phi)
    b_r = 2.0 * (G10 * ct + e * st)  # outward
    b_theta = G10 * st - e * ct  # southward
    b_phi = G11 * math.sin(phi) - H11 * math.cos(phi)  # eastward
    return np.array([-b_theta, b_phi, -b_r]) / _NT_PER_GAUSS


def declination_inclination(field_ned: np.ndarray) -> tuple[float, float]:
    """Declination (east of north) and inclination (down from horizontal) of a NED field, rad."""
    n, e, d = (float(a) for a in field_ned)
    return math.atan2(e, n), math.atan2(d, math.hypot(n, e))
