"""The rigid body of eq. (5) in MRPs, and its fixed-step RK4 integrator.

Eq. (5), NED earth frame, FRD body frame, ``R = C(sigma)^T`` (NOTES.md)::

    xi_dot    = v
    m v_dot   = m g e3 - R e3 T + d1          (d1 in NED, N)
    sigma_dot = G(sigma) omega                (eq. 3-4)
    J w_dot   = -w x J w + tau + d2           (tau, d2 in body axes, N m)

The inertia is diagonal (``VehicleModel.inertia_diag``). Everything is
written on scalars so the kernels allocate nothing per stage.

The rigid-body state here is the 12-vector ``y = [pos, vel, sigma, omega]``
(the first 12 entries of the plant state of :mod:`controller.model.state`). The
inputs ``u = [T, tau(3), d1(3), d2(3)]`` (10 entries): the actuator part is
given at the start, the middle and the end of the step (the exact actuator
response at those times); the disturbance part is evaluated by the
disturbance model (:mod:`sitl.physics.disturbances`) at each stage's time
*and state*, so a force that depends on the vehicle's velocity (the drag in
a wind of :class:`sitl.physics.disturbances.WindDisturbance`) is integrated
as part of eq. (5). For a model of time only, the two
middle stages see the same value, and the scheme is the classical
non-autonomous RK4. The MRP is mapped to its shadow set
after each step (:func:`shadow_inplace`), never inside the stages, so the
stages see a smooth trajectory.
"""

from __future__ import annotations

from numba import njit

from controller.math.mrp import thrust_axis_ned
from sitl.physics.disturbances import evaluate_into

__all__ = [
    "derivatives",
    "rk4_step",
    "shadow_inplace",
    "N_RB",
    "N_INPUT",
]

N_RB = 12  # rigid-body states: pos 0:3, vel 3:6, sigma 6:9, omega 9:12
N_INPUT = 10  # inputs: thrust 0, torque 1:4, d1 (force, NED) 4:7, d2 (torque, body) 7:10


@njit(cache=True)
def derivatives(y, u, mass, jx, jy, jz, gravity, out):
    """Right-hand side of eq. (5): writes ``dy/dt`` of the 12-state ``y`` into ``out``."""
    thrust = u[0]
    s0 = y[6]
    s1 = y[7]
    s2 = y[8]
    w0 = y[9]
    w1 = y[10]
    w2 = y[11]
    # translation
    out[0] = y[3]
    out[1] = y[4]
    out[2] = y[5]
    r0, r1, r2 = thrust_axis_ned(s0, s1, s2)
    inv_m = 1.0 / mass
    out[3] = (-r0 * thrust + u[4]) * inv_m
    out[4] = (-r1 * thrust + u[5]) * inv_m
    out[5] = gravity + (-r2 * thrust + u[6]) * inv_m
    # MRP kinematics, eqs. (3)-(4): 0.5 * (0.5 (1 - s.s) w + s x w + s (s.w))
    ss = s0 * s0 + s1 * s1 + s2 * s2
    sw = s0 * w0 + s1 * w1 + s2 * w2
    c = 0.5 * (1.0 - ss)
    out[6] = 0.5 * (c * w0 + (s1 * w2 - s2 * w1) + s0 * sw)
    out[7] = 0.5 * (c * w1 + (s2 * w0 - s0 * w2) + s1 * sw)
    out[8] = 0.5 * (c * w2 + (s0 * w1 - s1 * w0) + s2 * sw)
    # Euler's equation with diagonal J: J w_dot = -w x J w + tau + d2
    h0 = jx * w0
    h1 = jy * w1
    h2 = jz * w2
    out[9] = (-(w1 * h2 - w2 * h1) + u[1] + u[7]) / jx
    out[10] = (-(w2 * h0 - w0 * h2) + u[2] + u[8]) / jy
    out[11] = (-(w0 * h1 - w1 * h0) + u[3] + u[9]) / jz


@njit(cache=True)
def rk4_step(y, h, t, u_start, u_mid, u_end, dkind, dpar, mass, jx, jy, jz, gravity, work):
    """One classical RK4 step of length ``h`` (s) from time ``t``, in place on ``y`` (12,).

    ``u_start``, ``u_mid``, ``u_end`` carry the actuator outputs (entries 0-3)
    at ``t``, ``t + h/2``, ``t + h``; their disturbance entries (4-9) are
    written here by the disturbance model ``dkind`` / ``dpar`` at each stage's
    time and state (``u_start``'s are taken as already evaluated at ``(t, y)``).
    ``work`` is scratch of at least ``5 * 12`` floats.
    """
    k1 = work[0:12]
    k2 = work[12:24]
    k3 = work[24:36]
    k4 = work[36:48]
    yt = work[48:60]
    derivatives(y, u_start, mass, jx, jy, jz, gravity, k1)
    hh = 0.5 * h
    for i in range(12):
        yt[i] = y[i] + hh * k1[i]
    evaluate_into(dkind, dpar, t + hh, yt, u_mid, 4)
    derivatives(yt, u_mid, mass, jx, jy, jz, gravity, k2)
    for i in range(12):
        yt[i] = y[i] + hh * k2[i]
    evaluate_into(dkind, dpar, t + hh, yt, u_mid, 4)
    derivatives(yt, u_mid, mass, jx, jy, jz, gravity, k3)
    for i in range(12):
        yt[i] = y[i] + h * k3[i]
    evaluate_into(dkind, dpar, t + h, yt, u_end, 4)
    derivatives(yt, u_end, mass, jx, jy, jz, gravity, k4)
    h6 = h / 6.0
    for i in range(12):
        y[i] = y[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True)
def shadow_inplace(y, i0):
    """Replace the MRP ``y[i0:i0+3]`` by its shadow ``-s/|s|^2`` when ``|s| > 1``.

    Returns True when it switched. Same attitude, so ``R`` is continuous.
    """
    s0 = y[i0]
    s1 = y[i0 + 1]
    s2 = y[i0 + 2]
    ss = s0 * s0 + s1 * s1 + s2 * s2
    if ss > 1.0:
        y[i0] = -s0 / ss
        y[i0 + 1] = -s1 / ss
        y[i0 + 2] = -s2 / ss
        return True
    return False
