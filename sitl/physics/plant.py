"""The simulated vehicle: rigid body (eq. 5), actuators (eq. 16), disturbances, ground.

One numba kernel (:func:`_advance`) runs ``n`` whole RK4 steps per call from
Python, so a control period of two 1 ms steps is one call of a few
microseconds. State layout: :mod:`controller.model.state` (``POS, VEL, SIGMA,
OMEGA, THRUST, TORQUE``).

Per step of ``dt`` with the command held (zero-order hold):

1. saturate the command (:mod:`sitl.physics.actuators`);
2. if resting on the ground, release it when the thrust lifts it (:mod:`sitl.physics.ground`);
3. inputs at ``t``, ``t + dt/2``, ``t + dt``: exact actuator response; the
   disturbance model (:mod:`sitl.physics.disturbances`) at each RK4 stage's time and state;
4. RK4 of eq. (5) (:mod:`sitl.physics.rigid_body`) unless resting; MRP to its shadow
   set when ``|sigma| > 1``; touch-down check;
5. actuator state to its exact value at ``t + dt``.

Time is ``t0 + k dt`` with an integer step count ``k``, so it does not drift
and two runs with the same inputs give bit-identical states.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from controller.model.vehicle import VehicleModel
from controller.model.state import OMEGA, STATE_SIZE, THRUST, VEL
from sitl.physics.actuators import lag_response, motors_failed, saturate_thrust, saturate_torque
from sitl.physics.disturbances import N_PARAMS_MAX, Disturbance, NoDisturbance, evaluate_into
from sitl.physics.ground import Ground, lifts_off, touch_down
from sitl.physics.rigid_body import rk4_step, shadow_inplace

__all__ = ["Plant", "advance"]

# parameter array layout
_P_MASS, _P_JX, _P_JY, _P_JZ, _P_G = 0, 1, 2, 3, 4
_P_LAG_T, _P_LAG_TAU, _P_TMAX, _P_TAUMAX, _P_DT = 5, 6, 7, 8, 9
_P_GROUND, _P_GROUND_Z, _P_DKIND = 10, 11, 12
_P_DECAY_T_HALF, _P_DECAY_T, _P_DECAY_TAU_HALF, _P_DECAY_TAU = 13, 14, 15, 16
_P_GAIN_T, _P_GAIN_TAU = 17, 18
_P_MOTORS_OFF = 19  # bit mask of stopped rotors (a failure injected; 0: none)
_P_DIST = 20
_N_P = _P_DIST + N_PARAMS_MAX

# status array layout
_S_T0, _S_K, _S_ON_GROUND, _S_TOUCHDOWNS, _S_TD_SPEED, _S_SHADOW = 0, 1, 2, 3, 4, 5
_N_S = 8
# the layout entries a kernel stepping the plant itself reads (sitl.physics.world)
P_MASS, P_G, P_DT, P_DKIND, P_DIST = _P_MASS, _P_G, _P_DT, _P_DKIND, _P_DIST
S_T0, S_K, S_ON_GROUND = _S_T0, _S_K, _S_ON_GROUND


@njit(cache=True)
def _advance(x, p, s, thrust_d, tx, ty, tz, n):
    """Advance the plant ``n`` steps holding the command; returns 0, or -1 for a non-finite command."""
    if not (
        math.isfinite(thrust_d) and math.isfinite(tx) and math.isfinite(ty) and math.isfinite(tz)
    ):
        return -1
    mass = p[_P_MASS]
    jx = p[_P_JX]
    jy = p[_P_JY]
    jz = p[_P_JZ]
    g = p[_P_G]
    dt = p[_P_DT]
    kind = int(p[_P_DKIND])
    dpar = p[_P_DIST:]
    ground = p[_P_GROUND] != 0.0
    tmax = p[_P_TAUMAX]
    # saturated commands (eq. 16 input), times the actuators' gains (effectiveness; 1 = as commanded)
    gq = p[_P_GAIN_TAU]
    cT = saturate_thrust(thrust_d * p[_P_GAIN_T], p[_P_TMAX])
    c0 = saturate_torque(tx * gq, tmax)
    c1 = saturate_torque(ty * gq, tmax)
    c2 = saturate_torque(tz * gq, tmax)
    stopped = int(p[_P_MOTORS_OFF])
    if stopped:
        cT, c0, c1, c2 = motors_failed(cT, c0, c1, c2, stopped, p[_P_TMAX], tmax)
    eTh = p[_P_DECAY_T_HALF]
    eT = p[_P_DECAY_T]
    eQh = p[_P_DECAY_TAU_HALF]
    eQ = p[_P_DECAY_TAU]
    work = np.empty(60)
    u0 = np.empty(10)
    um = np.empty(10)
    u1 = np.empty(10)
    y = x[0:12]
    for _ in range(n):
        t = s[_S_T0] + s[_S_K] * dt
        T0 = x[12]
        q0 = x[13]
        q1 = x[14]
        q2 = x[15]
        # actuator outputs at t, t + dt/2, t + dt (exact first-order response)
        u0[0] = T0
        u0[1] = q0
        u0[2] = q1
        u0[3] = q2
        um[0] = lag_response(T0, cT, eTh)
        um[1] = lag_response(q0, c0, eQh)
        um[2] = lag_response(q1, c1, eQh)
        um[3] = lag_response(q2, c2, eQh)
        u1[0] = lag_response(T0, cT, eT)
        u1[1] = lag_response(q0, c0, eQ)
        u1[2] = lag_response(q1, c1, eQ)
        u1[3] = lag_response(q2, c2, eQ)
        evaluate_into(kind, dpar, t, y, u0, 4)
        if ground and s[_S_ON_GROUND] != 0.0:
            if lifts_off(x, T0, mass, g, u0[6]):
                s[_S_ON_GROUND] = 0.0
        if not (ground and s[_S_ON_GROUND] != 0.0):
            rk4_step(y, dt, t, u0, um, u1, kind, dpar, mass, jx, jy, jz, g, work)
            if shadow_inplace(y, 6):
                s[_S_SHADOW] += 1.0
            if ground:
                speed = touch_down(x, p[_P_GROUND_Z])
                if speed >= 0.0:
                    s[_S_ON_GROUND] = 1.0
                    s[_S_TOUCHDOWNS] += 1.0
                    s[_S_TD_SPEED] = speed
        x[12] = u1[0]
        x[13] = u1[1]
        x[14] = u1[2]
        x[15] = u1[3]
        s[_S_K] += 1.0
    return 0


advance = _advance  # for kernels that step the plant together with wind and sensors


class Plant:
    """The true vehicle, integrated with fixed-step RK4.

    Parameters
    ----------
    model : VehicleModel
        True mass, inertia, gravity, actuator lags and saturation.
    disturbance : Disturbance, optional
        ``d1``, ``d2`` of eq. (5); ``None`` means :class:`~sitl.physics.disturbances.NoDisturbance`.
    ground : Ground or None
        The ground plane; ``None`` for free flight (the paper scenario).
    dt : float
        RK4 step, s.
    x0 : ndarray (16,), optional
        Initial state. ``None``: at rest on the ground at the origin with ``T = 0``,
        or hovering at the origin with ``T = m g`` when ``ground`` is ``None``.
    t0 : float
        Initial time, s.
    thrust_gain, torque_gain : float
        Actuator effectiveness: the actuators are driven to ``gain x`` the command
        (before saturation); 1 (default) delivers what is commanded.
    """

    def __init__(
        self,
        model: VehicleModel,
        *,
        disturbance: Disturbance | None = None,
        ground: Ground | None = Ground(),
        dt: float = 0.001,
        x0: np.ndarray | None = None,
        t0: float = 0.0,
        thrust_gain: float = 1.0,
        torque_gain: float = 1.0,
    ) -> None:
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError("dt must be positive")
        if not (math.isfinite(thrust_gain) and thrust_gain > 0 and math.isfinite(torque_gain) and torque_gain > 0):
            raise ValueError("actuator gains must be positive")
        self.model = model
        self.disturbance = NoDisturbance() if disturbance is None else disturbance
        self.ground = ground
        self.dt = float(dt)
        p = np.zeros(_N_P)
        p[_P_MASS] = model.mass
        p[_P_JX:_P_JZ + 1] = model.inertia_diag
        p[_P_G] = model.gravity
        p[_P_LAG_T] = model.thrust_lag
        p[_P_LAG_TAU] = model.torque_lag
        p[_P_TMAX] = model.thrust_max
        p[_P_TAUMAX] = model.torque_max
        p[_P_DT] = self.dt
        p[_P_GROUND] = 0.0 if ground is None else 1.0
        p[_P_GROUND_Z] = 0.0 if ground is None else ground.height_ned
        p[_P_DKIND] = self.disturbance.kind
        p[_P_DECAY_T_HALF] = math.exp(-0.5 * self.dt / model.thrust_lag)
        p[_P_DECAY_T] = math.exp(-self.dt / model.thrust_lag)
        p[_P_DECAY_TAU_HALF] = math.exp(-0.5 * self.dt / model.torque_lag)
        p[_P_DECAY_TAU] = math.exp(-self.dt / model.torque_lag)
        p[_P_GAIN_T] = float(thrust_gain)
        p[_P_GAIN_TAU] = float(torque_gain)
        dp = np.asarray(self.disturbance.params, dtype=float)
        p[_P_DIST:_P_DIST + dp.shape[0]] = dp
        self._p = p
        self._x = np.zeros(STATE_SIZE)
        self._s = np.zeros(_N_S)
        self.reset(x0, t0)

    @classmethod
    def from_scenario(cls, scenario, disturbance=None) -> "Plant":
        """The true plant of a :class:`controller.scenario.Scenario`, at its initial state and time.

        ``disturbance`` replaces the scenario's own (e.g. the scenario's wrapped with the wind's drag).
        """
        from sitl.physics.disturbances import from_spec

        ground = Ground(scenario.ground_height_ned) if scenario.ground else None
        if disturbance is None:
            disturbance = from_spec(scenario.disturbance)
        return cls(
            scenario.vehicle, disturbance=disturbance, ground=ground,
            dt=scenario.plant_dt, x0=scenario.initial_state, t0=scenario.t0,
            thrust_gain=scenario.thrust_gain, torque_gain=scenario.torque_gain,
        )

    def reset(self, x0: np.ndarray | None = None, t0: float = 0.0) -> None:
        """Restart from ``x0`` at ``t0`` (see the constructor); clears the touch-down count."""
        if x0 is None:
            x = np.zeros(STATE_SIZE)
            if self.ground is None:
                x[THRUST] = self.model.hover_thrust
            else:
                x[2] = self.ground.height_ned
        else:
            x = np.array(x0, dtype=np.float64).reshape(STATE_SIZE)
            if not np.all(np.isfinite(x)):
                raise ValueError("x0 must be finite")
            shadow_inplace(x, 6)
        s = np.zeros(_N_S)
        s[_S_T0] = float(t0)
        s[_S_TD_SPEED] = -1.0
        if self.ground is not None and x[2] >= self.ground.height_ned:
            # at or below the surface: resting on it
            x[2] = self.ground.height_ned
            x[VEL] = 0.0
            x[OMEGA] = 0.0
            s[_S_ON_GROUND] = 1.0
        self._x[:] = x
        self._s[:] = s

    def step(self, thrust_d: float, torque_d_body: np.ndarray, n: int = 1) -> None:
        """Advance ``n`` RK4 steps of ``dt`` holding ``(thrust_d N, torque_d_body N m)``.

        Raises ``ValueError`` (state untouched) for a non-finite command.
        """
        if _advance(self._x, self._p, self._s, float(thrust_d), float(torque_d_body[0]),
                    float(torque_d_body[1]), float(torque_d_body[2]), int(n)):
            raise ValueError("non-finite actuator command")

    @property
    def t(self) -> float:
        """Simulated time, s."""
        s = self._s
        return s[_S_T0] + s[_S_K] * self.dt

    def t_after(self, n: int) -> float:
        """The simulated time :attr:`t` will read after ``n`` more RK4 steps (the same arithmetic), s."""
        s = self._s
        return s[_S_T0] + (s[_S_K] + n) * self.dt

    @property
    def motors_off(self) -> int:
        """The bit mask of stopped rotors (bit 0: motor 1 of PX4's quad X; :func:`~sitl.physics.actuators.motors_failed`)."""
        return int(self._p[_P_MOTORS_OFF])

    @motors_off.setter
    def motors_off(self, mask: int) -> None:
        self._p[_P_MOTORS_OFF] = float(int(mask) & 0xFF)

    @property
    def disturbance_params(self) -> np.ndarray:
        """The disturbance parameters the kernel reads, as a writable view (the wind writes its velocity)."""
        return self._p[_P_DIST:]

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x, p, s)``: the state, parameter and status arrays of :func:`advance`, for kernels that step
        the plant themselves (:mod:`sitl.physics.world`)."""
        return self._x, self._p, self._s

    @property
    def steps(self) -> int:
        """RK4 steps taken since the last reset."""
        return int(self._s[_S_K])

    @property
    def x(self) -> np.ndarray:
        """A copy of the 16-state (layout of :mod:`controller.model.state`)."""
        return self._x.copy()

    @property
    def on_ground(self) -> bool:
        return bool(self._s[_S_ON_GROUND])

    @property
    def touchdowns(self) -> int:
        """Touch-downs since the last reset."""
        return int(self._s[_S_TOUCHDOWNS])

    @property
    def last_touchdown_speed(self) -> float:
        """Impact speed of the last touch-down, m/s (``nan`` before the first)."""
        v = self._s[_S_TD_SPEED]
        return float("nan") if v < 0 else float(v)

    @property
    def shadow_switches(self) -> int:
        """Times the MRP was mapped to its shadow set since the last reset."""
        return int(self._s[_S_SHADOW])

    def __repr__(self) -> str:
        return f"Plant(t={self.t:.3f}, dt={self.dt}, disturbance={self.disturbance!r}, ground={self.ground!r})"
