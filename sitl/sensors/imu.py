"""The IMU: a 3-axis gyroscope and a 3-axis accelerometer sampled at every plant step (1 kHz).

Each axis of each sensor (the model of PX4's Gazebo IMU plugin, RotorS /
kalibr's noise model)::

    y = sat( M u + b_on + b(t) + n ),   n ~ N(0, N^2 / dt)   (white: angle / velocity random walk)
    b_dot = -b / tau + w,               w white with PSD K^2 (bias instability: first-order Gauss-Markov)

``u`` is the true angular rate (rad/s, body FRD) or specific force (m/s^2,
body FRD: ``R^T (v_dot - g e3)``, -g on z at rest), ``M = diag(1 + scale)
(I - [misalignment x])`` an optional scale and small-angle misalignment,
``b_on`` a turn-on bias drawn once (N(0, turn_on_bias_sigma^2) per axis),
``sat`` the full-scale range. The Gauss-Markov bias is discretised exactly
(``phi = exp(-dt/tau)``, drive variance ``K^2 tau / 2 (1 - phi^2)``), so its
Allan deviation is the continuous one; ``tau = 0`` makes it a random walk.

Defaults: the IMU of PX4's SITL vehicles (``iris.sdf`` of PX4-SITL_gazebo-classic:
gyroscopeNoiseDensity, gyroscopeRandomWalk, gyroscopeBiasCorrelationTime,
gyroscopeTurnOnBiasSigma and the accelerometer's), the ranges of a typical
flight-controller IMU (2000 deg/s, 16 g).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from controller.params import check_fields

__all__ = ["GyroParams", "AccelParams", "ImuParams", "pack_imu", "imu_sample", "imu_static_record",
           "IMU_NP", "IMU_NS", "IMU_NOISE_PER_SAMPLE", "IMU_ACCEL_RANGE"]


@dataclass(frozen=True)
class GyroParams:
    noise_density: float = 1.8665e-4  # rad/s/sqrt(Hz), white noise (angle random walk); PX4 iris.sdf
    bias_random_walk: float = 3.8785e-5  # rad/s^2/sqrt(Hz), bias drive K; PX4 iris.sdf
    bias_correlation_time: float = 1000.0  # s, Gauss-Markov tau (0: random walk); PX4 iris.sdf
    turn_on_bias_sigma: float = 0.0087  # rad/s, 1-sigma of the bias drawn at start; PX4 iris.sdf
    scale_factor: tuple[float, float, float] = (0.0, 0.0, 0.0)  # 1 (fraction of reading), per axis; optional
    misalignment: tuple[float, float, float] = (0.0, 0.0, 0.0)  # rad, small-angle rotation of the axes; optional
    full_scale: float = math.radians(2000.0)  # rad/s, saturation (2000 deg/s)

    def __post_init__(self) -> None:
        check_fields(self, signed=("scale_factor", "misalignment"), positive=("full_scale",))


@dataclass(frozen=True)
class AccelParams:
    noise_density: float = 1.86e-3  # m/s^2/sqrt(Hz), white noise (velocity random walk); PX4 iris.sdf
    bias_random_walk: float = 6.0e-3  # m/s^3/sqrt(Hz), bias drive K; PX4 iris.sdf
    bias_correlation_time: float = 300.0  # s, Gauss-Markov tau (0: random walk); PX4 iris.sdf
    turn_on_bias_sigma: float = 0.196  # m/s^2, 1-sigma of the bias drawn at start; PX4 iris.sdf
    scale_factor: tuple[float, float, float] = (0.0, 0.0, 0.0)  # 1, per axis; optional
    misalignment: tuple[float, float, float] = (0.0, 0.0, 0.0)  # rad; optional
    full_scale: float = 16.0 * 9.80665  # m/s^2, saturation (16 g)

    def __post_init__(self) -> None:
        check_fields(self, signed=("scale_factor", "misalignment"), positive=("full_scale",))


@dataclass(frozen=True)
class ImuParams:
    """Gyroscope and accelerometer; sampled at the plant's RK4 rate (1 kHz by default)."""

    gyro: GyroParams = field(default_factory=GyroParams)
    accel: AccelParams = field(default_factory=AccelParams)


# ---- packed parameters (per sensor block of 14: gyro at 0, accel at 14) ----------------------
_SD, _PHI, _BSD, _RANGE, _IDEAL, _M = 0, 1, 2, 3, 4, 5  # _M: 9 entries, row-major
_BLOCK = 14
IMU_NP = 2 * _BLOCK
IMU_ACCEL_RANGE = _BLOCK + _RANGE  # where the packed parameters hold the accelerometer's full scale (m/s^2)
IMU_NS = 12  # state: GM bias gyro (3), accel (3), turn-on bias gyro (3), accel (3)
IMU_NOISE_PER_SAMPLE = 12


def _pack_one(p, dt: float, out: np.ndarray) -> None:
    out[_SD] = p.noise_density / math.sqrt(dt)
    if p.bias_correlation_time > 0:
        phi = math.exp(-dt / p.bias_correlation_time)
        out[_PHI] = phi
        out[_BSD] = p.bias_random_walk * math.sqrt(0.5 * p.bias_correlation_time * (1.0 - phi * phi))
    else:
        out[_PHI] = 1.0
        out[_BSD] = p.bias_random_walk * math.sqrt(dt)
    out[_RANGE] = p.full_scale
    s = np.asarray(p.scale_factor, dtype=float)
    m = np.asarray(p.misalignment, dtype=float)
    ideal = not (np.any(s) or np.any(m))
    out[_IDEAL] = 1.0 if ideal else 0.0
    skew = np.array([[0.0, -m[2], m[1]], [m[2], 0.0, -m[0]], [-m[1], m[0], 0.0]])
    out[_M:_M + 9] = (np.diag(1.0 + s) @ (np.eye(3) - skew)).reshape(-1)


def pack_imu(params: ImuParams, dt: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Kernel arrays ``(prm, state)`` for sample interval ``dt`` (s); turn-on biases drawn from ``rng``.

    The Gauss-Markov biases start from their stationary distribution.
    """
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError("dt must be positive")
    prm = np.zeros(IMU_NP)
    _pack_one(params.gyro, dt, prm[0:_BLOCK])
    _pack_one(params.accel, dt, prm[_BLOCK:2 * _BLOCK])
    st = np.zeros(IMU_NS)
    draws = rng.standard_normal(12)
    for i, p in enumerate((params.gyro, params.accel)):
        sd_gm = p.bias_random_walk * math.sqrt(0.5 * p.bias_correlation_time) if p.bias_correlation_time > 0 else 0.0
        st[3 * i:3 * i + 3] = sd_gm * draws[3 * i:3 * i + 3]
        st[6 + 3 * i:9 + 3 * i] = p.turn_on_bias_sigma * draws[6 + 3 * i:9 + 3 * i]
    return prm, st


@njit(cache=True)
def _axis3(prm, o, st, b, noise, k, u0, u1, u2, out, oo):
    """One sensor's three axes: bias step, ``M u + biases + noise``, saturation; returns the new cursor."""
    phi = prm[o + _PHI]
    bsd = prm[o + _BSD]
    for i in range(3):
        st[b + i] = phi * st[b + i] + bsd * noise[k]
        k += 1
    if prm[o + _IDEAL] != 0.0:
        v0, v1, v2 = u0, u1, u2
    else:
        m = o + _M
        v0 = prm[m] * u0 + prm[m + 1] * u1 + prm[m + 2] * u2
        v1 = prm[m + 3] * u0 + prm[m + 4] * u1 + prm[m + 5] * u2
        v2 = prm[m + 6] * u0 + prm[m + 7] * u1 + prm[m + 8] * u2
    sd = prm[o + _SD]
    lim = prm[o + _RANGE]
    v = (v0, v1, v2)
    for i in range(3):
        y = v[i] + st[b + i] + st[b + 6 + i] + sd * noise[k]
        k += 1
        out[oo + i] = min(max(y, -lim), lim)
    return k


@njit(cache=True)
def imu_sample(prm, st, noise, k, t, wx, wy, wz, fx, fy, fz, out, o):
    """Write one sample ``t, gyro (3), accel (3)`` at ``out[o:o+7]``; reads 12 normals from ``noise[k:]``.

    ``w*`` the true body rate (rad/s), ``f*`` the true specific force (m/s^2, body). Returns the cursor.
    """
    out[o] = t
    k = _axis3(prm, 0, st, 0, noise, k, wx, wy, wz, out, o + 1)
    k = _axis3(prm, _BLOCK, st, 3, noise, k, fx, fy, fz, out, o + 4)
    return k


@njit(cache=True)
def _static_block(prm, st, noise, t0, dt, g, out):
    k = 0
    for j in range(out.shape[0]):
        k = imu_sample(prm, st, noise[j], 0, t0 + j * dt, 0.0, 0.0, 0.0, 0.0, 0.0, -g, out[j], 0)
    return k


def imu_static_record(params: ImuParams, duration: float, dt: float = 0.001, seed: int = 0,
                      gravity: float = 9.81, block_s: float | None = None, chunk: int = 200_000):
    """A long static record (level, at rest) of the IMU model, for its noise statistics.

    Returns ``(raw, means)``: ``raw`` the first ``chunk`` samples ``(n, 7)``,
    and, when ``block_s`` is given, the means of each ``block_s``-second block
    of gyro and accel ``(n_blocks, 6)`` over the whole ``duration`` (s). The
    samples come from :func:`imu_sample`, the kernel the simulator runs.
    """
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))
    prm, st = pack_imu(params, dt, rng)
    n = int(round(duration / dt))
    per_block = int(round(block_s / dt)) if block_s else 0
    if per_block:
        chunk = max(per_block, chunk // per_block * per_block)
    raw = None
    means = []
    done = 0
    out = np.empty((chunk, 7))
    noise = np.empty((chunk, IMU_NOISE_PER_SAMPLE))
    while done < n:
        m = min(chunk, n - done)
        rng.standard_normal(out=noise[:m])
        _static_block(prm, st, noise[:m], done * dt, dt, gravity, out[:m])
        if raw is None:
            raw = out[:m].copy()
        if per_block:
            full = m // per_block * per_block
            means.append(out[:full, 1:7].reshape(-1, per_block, 6).mean(axis=1))
        done += m
    return raw, (np.concatenate(means) if per_block else None)
