"""External disturbances ``d1`` (force, NED, N) and ``d2`` (torque, body, N m) of eq. (5).

A disturbance is an object the plant calls with the time and the vehicle's
state, ``evaluate(t, x)``, so a model may depend on where the vehicle is and
how it moves (a wind drag on the airspeed). Inside the plant's RK4 it is
evaluated by a numba kernel at every stage: each model is a ``kind`` code
plus a flat ``float64`` parameter array, and one kernel (:func:`evaluate_into`)
evaluates any of them from ``(t, y)``, ``y`` the rigid-body state (pos, vel,
sigma, omega). A new model is a new kind here and a subclass of
:class:`Disturbance`.

The plant's true mass and inertia come from the ``VehicleModel`` given to the
plant; the compound disturbances ``d1'``, ``d2'`` of eq. (12) that the ESOs
estimate also contain the model error against the controller's nominal
``m0``, ``J0`` (see :func:`compound_translational`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from controller.math.mrp import thrust_axis_ned
from sitl.physics.wind import W_NP, DragParams, drag_into, pack_drag

__all__ = [
    "KIND_NONE",
    "KIND_CONSTANT",
    "KIND_HARMONIC",
    "KIND_HARMONIC_PHASED",
    "KIND_WIND",
    "Disturbance",
    "NoDisturbance",
    "ConstantDisturbance",
    "HarmonicDisturbance",
    "PhasedHarmonicDisturbance",
    "PaperDisturbance",
    "WindDisturbance",
    "evaluate_into",
    "compound_translational",
    "compound_rotational",
    "from_spec",
    "DISTURBANCE_NAMES",
    "named",
]

KIND_NONE = 0
KIND_CONSTANT = 1  # params: force_ned(3), torque_body(3)
KIND_HARMONIC = 2  # params: 6 channels x (c, a, w_a, b, w_b): c + a sin(w_a t) + b cos(w_b t)
KIND_HARMONIC_PHASED = 3  # params: 6 channels x (c, a, w_a, p_a, b, w_b, p_b): c + a sin(w_a t + p_a) + b cos(w_b t + p_b)
KIND_WIND = 4  # params: the harmonic table, then the wind and drag model of sitl.physics.wind (W_*)

N_PARAMS_MAX = max(42, W_NP)


@njit(cache=True)
def evaluate_into(kind, p, t, y, out, o):
    """Write ``[d1 (3, NED, N), d2 (3, body, N m)]`` at time ``t`` and rigid-body state ``y`` into ``out[o:o+6]``.

    ``y`` is ``[pos_ned, vel_ned, sigma, omega_body]`` (the first 12 entries of the
    plant state); the models here depend on time only.
    """
    if kind == KIND_CONSTANT:
        for i in range(6):
            out[o + i] = p[i]
    elif kind == KIND_HARMONIC or kind == KIND_WIND:
        for i in range(6):
            j = 5 * i
            out[o + i] = p[j] + p[j + 1] * math.sin(p[j + 2] * t) + p[j + 3] * math.cos(p[j + 4] * t)
        if kind == KIND_WIND:
            drag_into(p, y, out, o)
    elif kind == KIND_HARMONIC_PHASED:
        for i in range(6):
            j = 7 * i
            out[o + i] = (p[j] + p[j + 1] * math.sin(p[j + 2] * t + p[j + 3])
                          + p[j + 4] * math.cos(p[j + 5] * t + p[j + 6]))
    else:
        for i in range(6):
            out[o + i] = 0.0


@njit(cache=True)
def _evaluate_many(kind, p, t, x, out):
    for k in range(t.shape[0]):
        evaluate_into(kind, p, t[k], x[k], out[k], 0)


class Disturbance:
    """Base class: a ``kind`` code and its parameter array (read by the plant kernel)."""

    kind: int = KIND_NONE

    def __init__(self) -> None:
        self.params = np.zeros(N_PARAMS_MAX)

    def evaluate(self, t: float, x: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(force_ned N, torque_body N m)`` at time ``t`` (s) and state ``x`` (16 or 12; None: at rest
        at the origin), from the same kernel as the plant."""
        out = np.zeros(6)
        y = np.zeros(12) if x is None else np.ascontiguousarray(x, dtype=np.float64)[:12]
        evaluate_into(self.kind, self.params, float(t), y, out, 0)
        return out[:3], out[3:]

    def evaluate_many(self, t: np.ndarray, x: np.ndarray | None = None) -> np.ndarray:
        """``(N, 6)`` array of ``[force_ned, torque_body]`` at the times ``t`` (s) and states ``x`` (N, >= 12)."""
        t = np.ascontiguousarray(t, dtype=np.float64)
        y = np.zeros((t.shape[0], 12)) if x is None else np.ascontiguousarray(np.asarray(x, dtype=np.float64)[:, :12])
        out = np.zeros((t.shape[0], 6))
        _evaluate_many(self.kind, self.params, t, y, out)
        return out

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class NoDisturbance(Disturbance):
    """``d1 = d2 = 0``."""

    kind = KIND_NONE


class ConstantDisturbance(Disturbance):
    """Constant ``d1 = force_ned`` (N, NED) and ``d2 = torque_body`` (N m, body)."""

    kind = KIND_CONSTANT

    def __init__(self, force_ned=(0.0, 0.0, 0.0), torque_body=(0.0, 0.0, 0.0)) -> None:
        super().__init__()
        f = np.asarray(force_ned, dtype=float).reshape(3)
        tq = np.asarray(torque_body, dtype=float).reshape(3)
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(tq))):
            raise ValueError("disturbance must be finite")
        self.force_ned = f.copy()
        self.torque_body = tq.copy()
        self.params[0:3] = f
        self.params[3:6] = tq

    def __repr__(self) -> str:
        return f"ConstantDisturbance(force_ned={self.force_ned.tolist()}, torque_body={self.torque_body.tolist()})"


def _coefficient_table(*columns) -> np.ndarray:
    """``(6 channels, len(columns))`` table, each column a scalar or 6 values; raises ``ValueError`` if not finite."""
    table = np.stack([np.broadcast_to(np.asarray(v, dtype=float), (6,)) for v in columns], axis=1)
    if not np.all(np.isfinite(table)):
        raise ValueError("disturbance must be finite")
    return table.copy()


class _TableDisturbance(Disturbance):
    """A model given by a coefficient table, one row per channel (``self.table``)."""

    table: np.ndarray

    def __repr__(self) -> str:
        return f"{type(self).__name__}(table={self.table.tolist()})"


class HarmonicDisturbance(_TableDisturbance):
    """Per channel ``c + a sin(w_a t) + b cos(w_b t)``; channels ``d1`` (N, NED) then ``d2`` (N m, body).

    Parameters
    ----------
    const, sin_amp, cos_amp : array_like (6,)
        ``c``, ``a``, ``b`` for ``[d1x, d1y, d1z, d2x, d2y, d2z]``, N or N m.
    sin_freq, cos_freq : float or array_like (6,)
        ``w_a``, ``w_b``, rad/s.
    """

    kind = KIND_HARMONIC

    def __init__(self, const=0.0, sin_amp=0.0, sin_freq=0.0, cos_amp=0.0, cos_freq=0.0) -> None:
        super().__init__()
        self.table = _coefficient_table(const, sin_amp, sin_freq, cos_amp, cos_freq)  # (6 channels, 5)
        self.params[: self.table.size] = self.table.reshape(-1)


class PhasedHarmonicDisturbance(_TableDisturbance):
    """Per channel ``c + a sin(w_a t + p_a) + b cos(w_b t + p_b)``: :class:`HarmonicDisturbance`
    (same parameters) with a phase on each term, ``sin_phase`` and ``cos_phase`` (rad, one or 6).

    A kind of its own, so the phase-free model keeps its kernel and its numbers.
    """

    kind = KIND_HARMONIC_PHASED

    def __init__(self, const=0.0, sin_amp=0.0, sin_freq=0.0, sin_phase=0.0, cos_amp=0.0, cos_freq=0.0,
                 cos_phase=0.0) -> None:
        super().__init__()
        self.table = _coefficient_table(const, sin_amp, sin_freq, sin_phase, cos_amp, cos_freq, cos_phase)
        self.params[: self.table.size] = self.table.reshape(-1)


class PaperDisturbance(HarmonicDisturbance):
    """Eqs. (59)-(60) of Section VI, optionally scaled by ``scale``.

    ``d1 = [0.2, 0.1, 0.1] sin(pi t) + [1.5, 1.0, 2.5] cos(pi t / 10)`` N (NED),
    ``d2 = 0.1 sin(pi t) + 0.1 cos(pi t / 10)`` N m on each body axis.
    """

    SIN_AMP = (0.2, 0.1, 0.1, 0.1, 0.1, 0.1)  # N (d1), N m (d2)
    COS_AMP = (1.5, 1.0, 2.5, 0.1, 0.1, 0.1)  # N (d1), N m (d2)
    SIN_FREQ = math.pi  # rad/s
    COS_FREQ = math.pi / 10.0  # rad/s

    def __init__(self, scale: float = 1.0) -> None:
        self.scale = float(scale)
        super().__init__(
            const=0.0,
            sin_amp=np.array(self.SIN_AMP) * self.scale,
            sin_freq=self.SIN_FREQ,
            cos_amp=np.array(self.COS_AMP) * self.scale,
            cos_freq=self.COS_FREQ,
        )

    def __repr__(self) -> str:
        return f"PaperDisturbance(scale={self.scale})"


class WindDisturbance(Disturbance):
    """A base disturbance (none, constant or harmonic, e.g. the paper's (59)-(60)) plus the drag of the wind.

    The drag model is :func:`sitl.physics.wind.drag_into` with ``drag``'s
    coefficients and the vehicle's true ``mass``; the wind velocity lives in
    :attr:`params` (``W_VEL``) and is rewritten every plant step by the wind
    process (:class:`sitl.physics.world.World`). Evaluated here, it is the
    force for the wind in :attr:`params` at the time of the call.
    """

    kind = KIND_WIND

    def __init__(self, base: Disturbance, drag: DragParams, mass: float, home_alt: float = 0.0) -> None:
        super().__init__()
        if base.kind == KIND_CONSTANT:
            self.params[0:30:5] = base.params[0:6]
        elif base.kind == KIND_HARMONIC:
            self.params[0:30] = base.params[0:30]
        elif base.kind != KIND_NONE:
            raise ValueError(f"{base!r} cannot be combined with wind")
        self.base = base
        self.drag = drag
        pack_drag(drag, float(mass), float(home_alt), self.params)

    def __repr__(self) -> str:
        return f"WindDisturbance({self.base!r}, {self.drag!r})"


def compound_translational(x: np.ndarray, d1_ned: np.ndarray, mass: float, mass0: float) -> np.ndarray:
    """True compound disturbance ``d1'`` of eq. (12), m/s^2, for states ``x`` (N, 16).

    ``d1' = v_dot - (g e3 - R e3 T / m0) = d1 / m + R e3 T (1/m0 - 1/m)``
    (``T`` the actual actuator thrust ``x[:, 12]``): what the translational ESO estimates.
    """
    x = np.ascontiguousarray(np.atleast_2d(x), dtype=np.float64)
    d1 = np.ascontiguousarray(np.atleast_2d(d1_ned), dtype=np.float64)
    out = np.empty((x.shape[0], 3))
    _compound_translational(x, d1, float(mass), float(mass0), out)
    return out


@njit(cache=True)
def _compound_translational(x, d1, mass, mass0, out):
    for k in range(x.shape[0]):
        r0, r1, r2 = thrust_axis_ned(x[k, 6], x[k, 7], x[k, 8])
        c = x[k, 12] * (1.0 / mass0 - 1.0 / mass)
        out[k, 0] = d1[k, 0] / mass + r0 * c
        out[k, 1] = d1[k, 1] / mass + r1 * c
        out[k, 2] = d1[k, 2] / mass + r2 * c


def compound_rotational(x: np.ndarray, d2_body: np.ndarray, inertia_diag, inertia0_diag) -> np.ndarray:
    """Lumped rotational disturbance ``w_dot - J0^-1 tau``, rad/s^2 (body), for states ``x`` (N, 16).

    ``w_dot = J^-1 (-w x J w + tau + d2)`` is the true angular acceleration and
    ``tau`` the actual actuator torque ``x[:, 13:16]``: everything the nominal
    control input does not explain, i.e. ``d2'`` of eq. (12) plus the nominal
    gyroscopic term ``-J0^-1 w x J0 w``. This is what a rotational ESO that is
    fed only ``J0^-1 tau`` lumps together (mapped to body rates; the reference
    terms ``R~ w_d_dot`` of (11) are not included).
    """
    x = np.atleast_2d(x)
    d2 = np.atleast_2d(d2_body)
    J = np.asarray(inertia_diag, dtype=float)
    J0 = np.asarray(inertia0_diag, dtype=float)
    w = x[:, 9:12]
    tau = x[:, 13:16]
    wdot_true = (-np.cross(w, w * J) + tau + d2) / J
    return wdot_true - tau / J0


#: The disturbances a simulator can be started with by name (``--disturbance``), without a scenario.
DISTURBANCE_NAMES = ("none", "paper")


def named(name: str) -> Disturbance:
    """The disturbance ``name`` of :data:`DISTURBANCE_NAMES` (``"paper"``: the paper's, Section VI, scale 1)."""
    if name not in DISTURBANCE_NAMES:
        raise ValueError(f"disturbance {name!r}: one of {', '.join(DISTURBANCE_NAMES)}")
    return from_spec({"kind": name})


def from_spec(spec) -> Disturbance:
    """Build a disturbance from a scenario's description (``controller.scenario.Scenario.disturbance``).

    ``{"kind": "none"}``, ``{"kind": "paper", "scale": s}``,
    ``{"kind": "constant", "force_ned": [...], "torque_body": [...]}`` or
    ``{"kind": "harmonic", "const", "sin_amp", "sin_freq", "cos_amp", "cos_freq"}``; with
    ``"sin_phase"`` or ``"cos_phase"`` (rad) a :class:`PhasedHarmonicDisturbance`.
    """
    kind = spec.get("kind", "none")
    if kind == "none":
        return NoDisturbance()
    if kind == "paper":
        return PaperDisturbance(scale=float(spec.get("scale", 1.0)))
    if kind == "constant":
        return ConstantDisturbance(spec.get("force_ned", (0.0, 0.0, 0.0)), spec.get("torque_body", (0.0, 0.0, 0.0)))
    if kind == "harmonic" and ("sin_phase" in spec or "cos_phase" in spec):
        return PhasedHarmonicDisturbance(
            const=spec.get("const", 0.0), sin_amp=spec.get("sin_amp", 0.0), sin_freq=spec.get("sin_freq", 0.0),
            sin_phase=spec.get("sin_phase", 0.0), cos_amp=spec.get("cos_amp", 0.0),
            cos_freq=spec.get("cos_freq", 0.0), cos_phase=spec.get("cos_phase", 0.0),
        )
    if kind == "harmonic":
        return HarmonicDisturbance(
            const=spec.get("const", 0.0), sin_amp=spec.get("sin_amp", 0.0), sin_freq=spec.get("sin_freq", 0.0),
            cos_amp=spec.get("cos_amp", 0.0), cos_freq=spec.get("cos_freq", 0.0),
        )
    raise ValueError(f"unknown disturbance kind {kind!r}")
