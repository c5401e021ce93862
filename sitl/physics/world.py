"""The plant with its surroundings: wind and sensors, stepped together in one numba kernel.

:class:`World` wraps a :class:`sitl.physics.plant.Plant` and offers the same
interface the scheduler and the in-process loop use (``t``, ``x``,
``on_ground``, ``dt``, ``t_after``, ``step``), plus what they need to carry
sensors: ``encode_state`` (a :class:`controller.transport.wire.SensedStateMsg`
when there are sensors) and :attr:`World.measurements`, the block of the
period that just ended (:mod:`controller.model.measurements`).

Per plant step of ``dt`` (1 ms), in one kernel call per control period:

1. the plant's RK4 step (:func:`sitl.physics.plant.advance`) with the wind
   velocity of the step's start in the disturbance parameters
   (:class:`sitl.physics.disturbances.WindDisturbance`: drag at every stage);
2. the wind at the new time (:func:`sitl.physics.wind.wind_step`);
3. an IMU sample at the new time (:mod:`sitl.sensors.imu`): the true body
   rate and the true specific force ``(C d1 - T e3) / m`` (``d1`` the
   disturbance force including drag; on the ground ``-C g e3``);
4. the magnetometer, barometer and GPS receiver when a sample is due
   (their rates and the GPS latency on simulated time).

All noise comes from :class:`sitl.sensors.noise.NoiseBank` (one ``--seed``),
so two worlds with the same seed give the same samples bit for bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from controller.model import measurements as M
from controller.model.geomagnetic import dipole_field_ned
from controller.transport import wire
from sitl.physics.disturbances import KIND_WIND, evaluate_into
from sitl.physics.plant import P_DIST, P_DKIND, P_G, P_MASS, S_K, S_ON_GROUND, S_T0, advance
from sitl.physics.wind import WIND_NP, WIND_NS, W_VEL, WindParams, pack_wind, wind_step
from sitl.sensors.barometer import BARO_NP, BARO_NS, baro_sample, pack_baro
from sitl.sensors.gps import GPS_NP, GPS_NS, add_outage, gps_tick, pack_gps
from sitl.sensors.imu import IMU_NP, IMU_NS, imu_sample, pack_imu
from sitl.sensors.magnetometer import MAG_NP, mag_sample, pack_mag
from sitl.sensors.noise import N_BARO, N_GPS, N_IMU, N_MAG, N_WIND, NoiseBank
from sitl.sensors.suite import SensorConfig

__all__ = ["World"]

# packed parameters: flags, dt, home down, then each part's parameters
_F, _DT, _HOME_DOWN = 0, 1, 2
_O_IMU = 4
_O_MAG = _O_IMU + IMU_NP
_O_BARO = _O_MAG + MAG_NP
_O_GPS = _O_BARO + BARO_NP
_O_WIND = _O_GPS + GPS_NP
_NP = _O_WIND + WIND_NP
_HAS_IMU, _HAS_MAG, _HAS_BARO, _HAS_GPS, _HAS_WIND = 1, 2, 4, 8, 16
# packed state: due times of the magnetometer and the barometer, then each part's state, then aux
_S_MAG_DUE, _S_BARO_DUE = 0, 1
_OS_IMU = 2
_OS_BARO = _OS_IMU + IMU_NS
_OS_GPS = _OS_BARO + BARO_NS
_OS_WIND = _OS_GPS + GPS_NS
_OS_AUX = _OS_WIND + WIND_NS  # the wind (3, NED m/s), d1 (3, NED N), d2 (3, body N m) at the period's end
_NS = _OS_AUX + 9


@njit(cache=True)
def _dcm_into(x, C):
    """``C(sigma)`` (earth to body) of the plant state's MRP into ``C`` (3x3), without allocating."""
    s0, s1, s2 = x[6], x[7], x[8]
    ss = s0 * s0 + s1 * s1 + s2 * s2
    den = (1.0 + ss) * (1.0 + ss)
    a = 4.0 * (1.0 - ss) / den
    b = 8.0 / den
    # C = I - a [s x] + b [s x]^2, [s x]^2 = s s^T - |s|^2 I
    C[0, 0] = 1.0 + b * (s0 * s0 - ss)
    C[1, 1] = 1.0 + b * (s1 * s1 - ss)
    C[2, 2] = 1.0 + b * (s2 * s2 - ss)
    C[0, 1] = a * s2 + b * s0 * s1
    C[1, 0] = -a * s2 + b * s0 * s1
    C[0, 2] = -a * s1 + b * s0 * s2
    C[2, 0] = a * s1 + b * s0 * s2
    C[1, 2] = a * s0 + b * s1 * s2
    C[2, 1] = -a * s0 + b * s1 * s2


@njit(cache=True)
def _specific_force(x, p, s, t, scratch, C):
    """True specific force (m/s^2, body) of the plant state ``x`` at ``t``; ``C`` gets ``C(sigma)``."""
    _dcm_into(x, C)
    m = p[P_MASS]
    if s[S_ON_GROUND] != 0.0:  # resting: the ground pushes back the weight
        g = p[P_G]
        return -C[0, 2] * g, -C[1, 2] * g, -C[2, 2] * g
    evaluate_into(int(p[P_DKIND]), p[P_DIST:], t, x[0:12], scratch, 0)
    d0, d1, d2 = scratch[0], scratch[1], scratch[2]
    T = x[12]
    return ((C[0, 0] * d0 + C[0, 1] * d1 + C[0, 2] * d2) / m,
            (C[1, 0] * d0 + C[1, 1] * d1 + C[1, 2] * d2) / m,
            (C[2, 0] * d0 + C[2, 1] * d1 + C[2, 2] * d2 - T) / m)


@njit(cache=True)
def _period(x, p, s, dt, thrust, tx, ty, tz, n, sp, ss, meas, noise, cur, limit):
    """``n`` plant steps with wind and sensors; returns -1 (non-finite command), 1 (refill noise) or 0."""
    flags = int(sp[_F])
    dpar = p[P_DIST:]
    scratch = np.zeros(6)
    C = np.empty((3, 3))
    meas[M.M_N_IMU] = 0.0
    mflags = int(meas[M.M_FLAGS]) & (M.PRESENT_IMU | M.PRESENT_GPS | M.PRESENT_BARO | M.PRESENT_MAG)
    nimu = 0
    for _ in range(n):
        if advance(x, p, s, thrust, tx, ty, tz, 1) != 0:
            return -1
        t = s[S_T0] + s[S_K] * dt
        if flags & _HAS_WIND:
            cur[N_WIND] = wind_step(sp[_O_WIND:], ss[_OS_WIND:], noise[N_WIND], cur[N_WIND], t, dt, x, dpar,
                                    sp[_HOME_DOWN])
        if flags & (_HAS_IMU | _HAS_MAG):
            fx, fy, fz = _specific_force(x, p, s, t, scratch, C)
            if flags & _HAS_IMU and nimu < M.MAX_IMU:
                cur[N_IMU] = imu_sample(sp[_O_IMU:], ss[_OS_IMU:], noise[N_IMU], cur[N_IMU], t, x[9], x[10], x[11],
                                        fx, fy, fz, meas, M.M_IMU + nimu * M.IMU_STRIDE)
                nimu += 1
            if flags & _HAS_MAG and t + 1e-9 >= ss[_S_MAG_DUE]:
                cur[N_MAG] = mag_sample(sp[_O_MAG:], noise[N_MAG], cur[N_MAG], t, C, meas, M.M_MAG)
                ss[_S_MAG_DUE] += sp[_O_MAG]
                mflags |= M.NEW_MAG
        if flags & _HAS_BARO and t + 1e-9 >= ss[_S_BARO_DUE]:
            cur[N_BARO] = baro_sample(sp[_O_BARO:], ss[_OS_BARO:], noise[N_BARO], cur[N_BARO], t, x[2], meas,
                                      M.M_BARO)
            ss[_S_BARO_DUE] += sp[_O_BARO]
            mflags |= M.NEW_BARO
        if flags & _HAS_GPS:
            k, new = gps_tick(sp[_O_GPS:], ss[_OS_GPS:], noise[N_GPS], cur[N_GPS], t, x, meas, M.M_GPS)
            cur[N_GPS] = k
            if new:
                mflags |= M.NEW_GPS
    meas[M.M_N_IMU] = nimu
    meas[M.M_FLAGS] = mflags
    _aux(x, p, s[S_T0] + s[S_K] * dt, ss, scratch)
    for i in range(cur.shape[0]):
        if cur[i] > limit:
            return 1
    return 0


@njit(cache=True)
def _first_samples(x, p, s, t, sp, ss, meas, noise, cur):
    """The magnetometer's and barometer's samples at the start, so the first state carries them (and the
    GPS receiver's first, delivered a latency later)."""
    flags = int(sp[_F])
    mflags = int(meas[M.M_FLAGS])
    if flags & _HAS_MAG:
        C = np.empty((3, 3))
        _specific_force(x, p, s, t, np.zeros(6), C)
        cur[N_MAG] = mag_sample(sp[_O_MAG:], noise[N_MAG], cur[N_MAG], t, C, meas, M.M_MAG)
        ss[_S_MAG_DUE] = t + sp[_O_MAG]
        mflags |= M.NEW_MAG
    if flags & _HAS_BARO:
        cur[N_BARO] = baro_sample(sp[_O_BARO:], ss[_OS_BARO:], noise[N_BARO], cur[N_BARO], t, x[2], meas, M.M_BARO)
        ss[_S_BARO_DUE] = t + sp[_O_BARO]
        mflags |= M.NEW_BARO
    if flags & _HAS_GPS:
        cur[N_GPS], _ = gps_tick(sp[_O_GPS:], ss[_OS_GPS:], noise[N_GPS], cur[N_GPS], t, x, meas, M.M_GPS)
    meas[M.M_FLAGS] = mflags


@njit(cache=True)
def _aux(x, p, t, ss, scratch):
    dpar = p[P_DIST:]
    evaluate_into(int(p[P_DKIND]), dpar, t, x[0:12], scratch, 0)
    for i in range(3):
        ss[_OS_AUX + i] = dpar[W_VEL + i] if int(p[P_DKIND]) == KIND_WIND else 0.0
    for i in range(6):
        ss[_OS_AUX + 3 + i] = scratch[i]


class World:
    """A plant with wind and sensors (module docstring).

    Parameters
    ----------
    plant : sitl.physics.plant.Plant
        Built with a :class:`~sitl.physics.disturbances.WindDisturbance` when ``wind`` is given.
    sensors : SensorConfig, optional
        The sensors to simulate; None: none (the messages stay ``StateMsg``).
    wind : WindParams, optional
        The wind process; None or inactive: the plant's disturbance as it is.
    seed : int
        The one seed of every random number (:class:`~sitl.sensors.noise.NoiseBank`).
    """

    def __init__(self, plant, *, sensors: SensorConfig | None = None, wind: WindParams | None = None,
                 seed: int = 0) -> None:
        self.plant = plant
        self.dt = plant.dt
        self.sensors = sensors
        self.wind = wind if wind is not None and wind.active else None
        if self.wind is not None and plant.disturbance.kind != KIND_WIND:
            raise ValueError("wind needs a plant built with a WindDisturbance (sitl.physics.factory.build_plant)")
        self.bank = NoiseBank(seed)
        self._x, self._p, self._s = plant.arrays()
        t0 = plant.t
        sp = np.zeros(_NP)
        ss = np.zeros(_NS)
        sp[_DT] = self.dt
        sp[_HOME_DOWN] = plant.ground.height_ned if plant.ground is not None else 0.0
        flags = 0
        present = 0
        if sensors is not None:
            if sensors.imu is not None:
                flags |= _HAS_IMU
                present |= M.PRESENT_IMU
                sp[_O_IMU:_O_MAG], ss[_OS_IMU:_OS_BARO] = pack_imu(sensors.imu, self.dt, self.bank.generator("imu"))
            if sensors.mag is not None:
                flags |= _HAS_MAG
                present |= M.PRESENT_MAG
                sp[_O_MAG:_O_BARO] = pack_mag(sensors.mag, dipole_field_ned(sensors.home_lat, sensors.home_lon))
                ss[_S_MAG_DUE] = t0
            if sensors.baro is not None:
                flags |= _HAS_BARO
                present |= M.PRESENT_BARO
                sp[_O_BARO:_O_GPS], ss[_OS_BARO:_OS_GPS] = pack_baro(sensors.baro, sensors.home_alt, t0)
                ss[_S_BARO_DUE] = t0
            if sensors.gps is not None:
                flags |= _HAS_GPS
                present |= M.PRESENT_GPS
                sp[_O_GPS:_O_WIND], ss[_OS_GPS:_OS_WIND] = pack_gps(sensors.gps, t0, self.bank.generator("gps"))
        if self.wind is not None:
            flags |= _HAS_WIND
            sp[_O_WIND:_NP], ss[_OS_WIND:_OS_AUX] = pack_wind(self.wind, self.bank.generator("wind"))
        sp[_F] = flags
        self._sp, self._ss = sp, ss
        self.meas = M.empty_measurements()
        self.meas[M.M_FLAGS] = present
        if self.wind is not None:  # the wind at the start (a step of no length)
            cur = self.bank.cursor
            cur[N_WIND] = wind_step(sp[_O_WIND:], ss[_OS_WIND:], self.bank.buf[N_WIND], cur[N_WIND], t0, 0.0,
                                    self._x, plant.disturbance_params, sp[_HOME_DOWN])
        _aux(self._x, self._p, t0, ss, np.zeros(6))
        _first_samples(self._x, self._p, self._s, t0, sp, ss, self.meas, self.bank.buf, self.bank.cursor)
        self._encode = wire.encode_sensed_state if sensors is not None else None

    # -- what the scheduler and the in-process loop use ------------------------------------------
    @property
    def t(self) -> float:
        return self.plant.t

    @property
    def x(self) -> np.ndarray:
        return self._x.copy()

    @property
    def on_ground(self) -> bool:
        return self.plant.on_ground

    def t_after(self, n: int) -> float:
        return self.plant.t_after(n)

    def step(self, thrust_d: float, torque_d_body, n: int = 1) -> None:
        """``n`` plant steps holding the command, with wind and sensors (``ValueError`` for a non-finite one)."""
        bank = self.bank
        rc = _period(self._x, self._p, self._s, self.dt, float(thrust_d), float(torque_d_body[0]),
                     float(torque_d_body[1]), float(torque_d_body[2]), int(n), self._sp, self._ss, self.meas,
                     bank.buf, bank.cursor, bank.limit)
        if rc:
            if rc < 0:
                raise ValueError("non-finite actuator command")
            bank.refill()

    def encode_state(self, seq: int, t: float, x: np.ndarray, on_ground: bool, t_next: float) -> bytes:
        """The state message of step ``seq``: with the period's sensor samples when there are sensors."""
        if self._encode is None:
            return wire.encode_state(seq, t, x, on_ground, t_next)
        return self._encode(seq, t, x, on_ground, t_next, self.meas)

    # -- for logs, tests and faults -----------------------------------------------------------------
    @property
    def measurements(self) -> np.ndarray:
        """The sensor block of the period that ended at :attr:`t` (reused: copy to keep)."""
        return self.meas

    @property
    def wind_ned(self) -> np.ndarray:
        """The wind velocity at the vehicle now (m/s, NED)."""
        return self._ss[_OS_AUX:_OS_AUX + 3].copy()

    @property
    def disturbance_now(self) -> np.ndarray:
        """``[d1 (N, NED), d2 (N m, body)]`` now: the disturbance with the drag of the wind."""
        return self._ss[_OS_AUX + 3:_OS_AUX + 9].copy()

    @property
    def imu_bias(self) -> np.ndarray:
        """The true IMU biases now: gyro (3, rad/s) then accel (3, m/s^2) (turn-on + Gauss-Markov)."""
        b = self._ss[_OS_IMU:_OS_IMU + 12]
        return np.concatenate([b[0:3] + b[6:9], b[3:6] + b[9:12]])

    def gps_outage(self, start: float, duration: float) -> None:
        """No GPS fix from ``start`` for ``duration`` s of simulated time (on demand)."""
        if self.sensors is None or self.sensors.gps is None:
            raise ValueError("no GPS receiver to take out")
        add_outage(self._sp[_O_GPS:_O_WIND], float(start), float(duration))

    def __getattr__(self, name):  # touchdowns, steps, ...: the plant's
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self.plant, name)

    def __repr__(self) -> str:
        return f"World({self.plant!r}, sensors={self.sensors is not None}, wind={self.wind!r})"
