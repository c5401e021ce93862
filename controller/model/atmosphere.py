"""The International Standard Atmosphere's troposphere (0-11 km), as the barometer and the estimator see it.

``p(h) = P0 (1 - L h / T0)^(g0 / (R L))``, ``T(h) = T0 - L h``, ``rho = p / (R T)``,
``h`` the geopotential altitude above mean sea level (m). The simulated
barometer turns the vehicle's altitude into a pressure with :func:`pressure`;
the estimator turns a pressure back into an altitude with
:func:`pressure_altitude`. PX4's simulated barometer uses the same model with
rounded constants (288 K, exponent 5.256).
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["P0", "T0", "LAPSE", "G0", "R_AIR", "pressure", "temperature", "density", "pressure_altitude"]

P0 = 101325.0  # Pa, sea-level pressure
T0 = 288.15  # K, sea-level temperature
LAPSE = 0.0065  # K/m, temperature lapse rate
G0 = 9.80665  # m/s^2, standard gravity
R_AIR = 287.05287  # J/(kg K), specific gas constant of dry air
_N = G0 / (R_AIR * LAPSE)  # 5.25588, the pressure exponent


@njit(cache=True)
def pressure(h):
    """Static pressure (Pa) at altitude ``h`` (m above mean sea level)."""
    return P0 * (1.0 - LAPSE * h / T0) ** _N


@njit(cache=True)
def temperature(h):
    """Air temperature (K) at altitude ``h`` (m)."""
    return T0 - LAPSE * h


@njit(cache=True)
def density(h):
    """Air density (kg/m^3) at altitude ``h`` (m)."""
    return pressure(h) / (R_AIR * temperature(h))


@njit(cache=True)
def pressure_altitude(p):
    """Altitude (m above mean sea level) at which the standard atmosphere has pressure ``p`` (Pa)."""
    return T0 / LAPSE * (1.0 - math.pow(p / P0, 1.0 / _N))
