"""The GPS receiver: position and velocity at a fixed rate, delivered after a latency, with fix and outages.

Each sample is taken at ``t_k = t0 + k / rate`` (its time of validity) from
the true state, and delivered ``latency`` later::

    pos = pos_true + b + n_p,   n_p ~ N(0, diag(noise_h^2, noise_h^2, noise_v^2))    (m, NED about home)
    vel = vel_true + n_v,       n_v ~ N(0, diag(vel_noise^2))                        (m/s, NED)
    b_dot = -b / tau + w        (optional correlated error; off by default)

with the fix type, satellites, eph/epv (the 1-sigma accuracies the receiver
reports, m) and hdop/vdop of a receiver with a 3D fix. During an outage
(``outages``: (start, duration) pairs, s of simulated time, or
:meth:`sitl.sensors.suite.Sensors.gps_outage` at run time) the receiver
still reports at its rate but with no fix: fix type 0, no satellites,
accuracies 100 m (PX4's no-fix values), position and velocity zero.

Defaults: PX4's simulated receiver (``sensor_gps_sim``: 8 Hz, white noise
0.2 m horizontal, 0.5 m vertical, velocity 0.06 / 0.077 / 0.158 m/s, eph 0.9 m,
epv 1.78 m, hdop 0.7, vdop 1.1, ``SIM_GPS_USED`` 10 satellites) with the
latency of PX4's Gazebo GPS plugin (120 ms).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from controller.model.measurements import GPS_FIX_3D, GPS_FIX_NONE, GPS_SIZE
from controller.params import check_fields

__all__ = ["GpsParams", "pack_gps", "gps_tick", "GPS_NP", "GPS_NS", "GPS_NOISE_PER_SAMPLE", "MAX_OUTAGES",
           "add_outage"]

MAX_OUTAGES = 8
_RING = 64  # samples in flight at most (latency <= 63 / rate)


@dataclass(frozen=True)
class GpsParams:
    rate_hz: float = 8.0  # Hz; PX4 sensor_gps_sim (125 ms)
    latency: float = 0.12  # s, from time of validity to delivery; PX4 Gazebo GPS plugin
    noise_h: float = 0.2  # m, 1-sigma white position noise, north and east; PX4 sensor_gps_sim
    noise_v: float = 0.5  # m, 1-sigma white position noise, down; PX4 sensor_gps_sim
    vel_noise: tuple[float, float, float] = (0.06, 0.077, 0.158)  # m/s, 1-sigma N, E, D; PX4 sensor_gps_sim
    bias_sigma_h: float = 0.0  # m, stationary 1-sigma of a correlated horizontal error; 0: none
    bias_sigma_v: float = 0.0  # m, the same, vertical
    bias_correlation_time: float = 60.0  # s, of the correlated error
    eph: float = 0.9  # m, horizontal accuracy reported with a fix; PX4 sensor_gps_sim
    epv: float = 1.78  # m, vertical accuracy reported with a fix; PX4 sensor_gps_sim
    hdop: float = 0.7  # 1, reported with a fix; PX4 sensor_gps_sim
    vdop: float = 1.1  # 1, reported with a fix; PX4 sensor_gps_sim
    satellites: int = 10  # satellites used (>= 4: 3D fix); PX4 SIM_GPS_USED
    outages: tuple[tuple[float, float], ...] = ()  # (start s, duration s) of simulated time with no fix

    def __post_init__(self) -> None:
        check_fields(self, positive=("rate_hz", "bias_correlation_time"))
        if int(self.satellites) != self.satellites or self.satellites > 255:
            raise ValueError(f"GpsParams.satellites: {self.satellites!r} must be a whole number 0..255")
        if self.latency * self.rate_hz > _RING - 1:
            raise ValueError(f"GpsParams.latency: {self.latency!r} s is more than {_RING - 1} samples at "
                             f"{self.rate_hz:g} Hz")
        if len(self.outages) > MAX_OUTAGES:
            raise ValueError(f"GpsParams.outages: at most {MAX_OUTAGES}")
        for o in self.outages:
            if len(o) != 2 or not all(math.isfinite(a) for a in o) or o[1] < 0:
                raise ValueError(f"GpsParams.outages: {o!r} is not a (start, duration >= 0) pair of seconds")


_PERIOD, _LAT, _SDH, _SDV, _SDVEL, _BSDH, _BSDV, _BTAU, _EPH, _EPV, _HDOP, _VDOP, _SATS, _NOUT = (
    0, 1, 2, 3, 4, 7, 8, 9, 10, 11, 12, 13, 14, 15)
_OUT = 16  # MAX_OUTAGES (start, end) pairs
GPS_NP = _OUT + 2 * MAX_OUTAGES
_S_DUE, _S_BIAS, _S_LAST, _S_HEAD, _S_COUNT, _S_RING = 0, 1, 4, 5, 6, 8
GPS_NS = _S_RING + _RING * GPS_SIZE
GPS_NOISE_PER_SAMPLE = 9


def pack_gps(params: GpsParams, t0: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Kernel arrays ``(prm, state)``: the first sample is taken at ``t0``; the correlated error starts
    from its stationary distribution (drawn from ``rng``)."""
    prm = np.zeros(GPS_NP)
    prm[_PERIOD] = 1.0 / params.rate_hz
    prm[_LAT] = params.latency
    prm[_SDH] = params.noise_h
    prm[_SDV] = params.noise_v
    prm[_SDVEL:_SDVEL + 3] = params.vel_noise
    prm[_BSDH] = params.bias_sigma_h
    prm[_BSDV] = params.bias_sigma_v
    prm[_BTAU] = params.bias_correlation_time
    prm[_EPH], prm[_EPV], prm[_HDOP], prm[_VDOP] = params.eph, params.epv, params.hdop, params.vdop
    prm[_SATS] = params.satellites
    for start, duration in params.outages:
        add_outage(prm, start, duration)
    st = np.zeros(GPS_NS)
    st[_S_DUE] = t0
    st[_S_LAST] = t0
    d = rng.standard_normal(3)
    st[_S_BIAS:_S_BIAS + 3] = d * np.array([params.bias_sigma_h, params.bias_sigma_h, params.bias_sigma_v])
    return prm, st


def add_outage(prm: np.ndarray, start: float, duration: float) -> None:
    """Schedule a loss of fix from ``start`` for ``duration`` s (simulated) in packed parameters."""
    n = int(prm[_NOUT])
    if n >= MAX_OUTAGES:
        raise ValueError(f"at most {MAX_OUTAGES} GPS outages")
    if not (math.isfinite(start) and math.isfinite(duration) and duration >= 0):
        raise ValueError(f"GPS outage ({start!r}, {duration!r}): not a (start, duration >= 0) pair of seconds")
    prm[_OUT + 2 * n] = start
    prm[_OUT + 2 * n + 1] = start + duration
    prm[_NOUT] = n + 1


@njit(cache=True)
def _measure(prm, st, noise, k, t, x, row):
    """A sample at ``t`` of state ``x`` into ``row`` (GPS_SIZE); returns the cursor."""
    dt = t - st[_S_LAST]
    st[_S_LAST] = t
    phi = math.exp(-dt / prm[_BTAU])
    c = math.sqrt(max(1.0 - phi * phi, 0.0))
    for i in range(3):
        sd = prm[_BSDV] if i == 2 else prm[_BSDH]
        st[_S_BIAS + i] = phi * st[_S_BIAS + i] + sd * c * noise[k]
        k += 1
    out = False
    for j in range(int(prm[_NOUT])):
        if prm[_OUT + 2 * j] <= t < prm[_OUT + 2 * j + 1]:
            out = True
    fix = not out and prm[_SATS] >= 4
    row[0] = t
    for i in range(3):
        sd = prm[_SDV] if i == 2 else prm[_SDH]
        p = x[i] + st[_S_BIAS + i] + sd * noise[k]
        v = x[3 + i] + prm[_SDVEL + i] * noise[k + 1]
        k += 2
        row[1 + i] = p if fix else 0.0
        row[4 + i] = v if fix else 0.0
    if fix:
        row[7], row[8], row[9], row[10] = prm[_EPH], prm[_EPV], prm[_HDOP], prm[_VDOP]
        row[11] = GPS_FIX_3D
        row[12] = prm[_SATS]
    else:
        row[7] = row[8] = row[9] = row[10] = 100.0
        row[11] = GPS_FIX_NONE
        row[12] = 0.0
    return k


@njit(cache=True)
def gps_tick(prm, st, noise, k, t, x, out, o):
    """At plant time ``t``: take a sample if one is due, deliver the oldest whose latency has passed.

    Returns ``(cursor, delivered)``; a delivered sample is written at ``out[o:o+GPS_SIZE]``.
    """
    if t + 1e-9 >= st[_S_DUE]:
        n = int(st[_S_COUNT])
        slot = (int(st[_S_HEAD]) + n) % _RING
        r = _S_RING + slot * GPS_SIZE
        k = _measure(prm, st, noise, k, t, x, st[r:r + GPS_SIZE])
        st[_S_COUNT] = n + 1
        st[_S_DUE] += prm[_PERIOD]
    delivered = False
    while st[_S_COUNT] > 0:
        r = _S_RING + int(st[_S_HEAD]) * GPS_SIZE
        if t + 1e-9 < st[r] + prm[_LAT]:
            break
        for i in range(GPS_SIZE):
            out[o + i] = st[r + i]
        st[_S_HEAD] = (int(st[_S_HEAD]) + 1) % _RING
        st[_S_COUNT] -= 1
        delivered = True
    return k, delivered
