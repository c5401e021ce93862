"""The barometer: static pressure from the standard atmosphere at the vehicle's altitude, drift and noise.

``p = p_ISA(h_home - z) + offset + drift(t) + n``, ``n ~ N(0, sigma^2)`` per
sample (Pa); ``drift(t) = drift_rate t + a random walk of drift_random_walk``
(Pa, Pa/sqrt(s)); temperature ``T_ISA(h) - 273.15 + temperature_offset`` (deg C).
The altitude is the home altitude (m above mean sea level) minus the NED down
coordinate. Defaults: PX4's simulated barometer (``sensor_baro_sim``: 20 Hz,
1 Pa RMS noise, no drift, ``SIM_BARO_OFF_P`` and ``SIM_BARO_OFF_T`` 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from controller.model import atmosphere
from controller.params import check_fields

__all__ = ["BaroParams", "pack_baro", "baro_sample", "BARO_NP", "BARO_NS", "BARO_NOISE_PER_SAMPLE"]


@dataclass(frozen=True)
class BaroParams:
    rate_hz: float = 20.0  # Hz; PX4 sensor_baro_sim
    noise_sigma: float = 1.0  # Pa, 1-sigma per sample; PX4 sensor_baro_sim
    drift_rate: float = 0.0  # Pa/s, a steady drift of the reading; PX4 sensor_baro_sim (0)
    drift_random_walk: float = 0.0  # Pa/sqrt(s), a random-walk drift; 0: none
    offset: float = 0.0  # Pa, constant offset of the reading; PX4 SIM_BARO_OFF_P
    temperature_offset: float = 0.0  # K, offset of the temperature reading; PX4 SIM_BARO_OFF_T

    def __post_init__(self) -> None:
        check_fields(self, signed=("drift_rate", "offset", "temperature_offset"), positive=("rate_hz",))


_PERIOD, _SD, _RATE, _RW, _OFF, _TOFF, _HOME = range(7)
BARO_NP = 7
BARO_NS = 2  # drift (Pa), time of the last sample (s)
BARO_NOISE_PER_SAMPLE = 2


def pack_baro(params: BaroParams, home_alt: float, t0: float) -> tuple[np.ndarray, np.ndarray]:
    """Kernel arrays ``(prm, state)``; ``home_alt`` m above mean sea level, ``t0`` the start time (s)."""
    if not math.isfinite(home_alt):
        raise ValueError("home altitude must be finite")
    prm = np.array([1.0 / params.rate_hz, params.noise_sigma, params.drift_rate, params.drift_random_walk,
                    params.offset, params.temperature_offset, float(home_alt)])
    return prm, np.array([0.0, float(t0)])


@njit(cache=True)
def baro_sample(prm, st, noise, k, t, down, out, o):
    """Write ``t, pressure (Pa), temperature (deg C)`` at ``out[o:o+3]`` for NED down ``down`` (m)."""
    dt = t - st[1]
    st[1] = t
    st[0] += prm[_RATE] * dt + prm[_RW] * math.sqrt(max(dt, 0.0)) * noise[k]
    k += 1
    h = prm[_HOME] - down
    out[o] = t
    out[o + 1] = atmosphere.pressure(h) + prm[_OFF] + st[0] + prm[_SD] * noise[k]
    k += 1
    out[o + 2] = atmosphere.temperature(h) - 273.15 + prm[_TOFF]
    return k
