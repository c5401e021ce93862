"""The magnetometer: the Earth's field at home (a tilted dipole) in body axes, plus offset and noise.

``m = R^T m_ned + offset + n``, ``n ~ N(0, sigma^2)`` per axis and sample,
gauss, body FRD. ``m_ned`` comes from :func:`controller.model.geomagnetic.dipole_field_ned`
at the home position (the estimator predicts it from the same function).
Defaults: PX4's simulated magnetometer (``sensor_mag_sim``: 50 Hz, noise
0.02, 0.02, 0.03 gauss, offsets ``SIM_MAG_OFFSET_*`` 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from controller.params import check_fields

__all__ = ["MagParams", "pack_mag", "mag_sample", "MAG_NP", "MAG_NOISE_PER_SAMPLE"]


@dataclass(frozen=True)
class MagParams:
    rate_hz: float = 50.0  # Hz, samples per second; PX4 sensor_mag_sim
    noise_sigma: tuple[float, float, float] = (0.02, 0.02, 0.03)  # gauss, 1-sigma per axis and sample; PX4
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # gauss, hard-iron offset per axis; PX4 SIM_MAG_OFFSET_*

    def __post_init__(self) -> None:
        check_fields(self, signed=("offset",), positive=("rate_hz",))


_PERIOD, _SD, _OFF, _FIELD = 0, 1, 4, 7
MAG_NP = 10
MAG_NOISE_PER_SAMPLE = 3


def pack_mag(params: MagParams, field_ned: np.ndarray) -> np.ndarray:
    """Kernel parameters: period (s), noise sd (3), offset (3), the earth field (3, gauss NED)."""
    prm = np.zeros(MAG_NP)
    prm[_PERIOD] = 1.0 / params.rate_hz
    prm[_SD:_SD + 3] = params.noise_sigma
    prm[_OFF:_OFF + 3] = params.offset
    prm[_FIELD:_FIELD + 3] = field_ned
    return prm


@njit(cache=True)
def mag_sample(prm, noise, k, t, C, out, o):
    """Write ``t, field (3)`` at ``out[o:o+4]``; ``C = R^T`` (earth to body, 3x3). Returns the cursor."""
    out[o] = t
    f0 = prm[_FIELD]
    f1 = prm[_FIELD + 1]
    f2 = prm[_FIELD + 2]
    for i in range(3):
        out[o + 1 + i] = (C[i, 0] * f0 + C[i, 1] * f1 + C[i, 2] * f2 + prm[_OFF + i]
                          + prm[_SD + i] * noise[k])
        k += 1
    return k
