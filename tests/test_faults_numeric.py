"""Numerical faults: nothing non-finite propagates; singular attitudes stay finite.

- The wire refuses any NaN or inf in a state or command (every slot tried),
  the plant refuses a non-finite command and keeps its state, the autopilot
  holds its last finite command when the state or its controller's output is
  non-finite.
- Every controller (Wang-Su paper and repaired, geometric SE(3), adaptive
  backstepping), closed loop with the real plant, stays finite when the
  attitude crosses the MRP shadow switch (|sigma| = 1: a half turn; yawing
  through 180 degrees) and when the reference asks for a thrust vector near
  zero (free fall, acc = g e3) or pointing up (acc = 2 g e3: it would have to
  fly inverted).
- Over real zenoh and UDP: non-finite StateMsg published at a real adapter
  process never reach its MAVLink telemetry (the last finite state stays).
"""

from __future__ import annotations

import math
import struct
import time

import numpy as np
import pytest

from controller.math import mrp
from controller.transport import wire
from controller.laws.desired_attitude import desired_attitude
from controller.scenario import load_scenario, make_controller
from controller.trajectory.base import Trajectory
from controller.model.state import REF_ACC, REF_POS, REF_VEL, REF_YAW, REFERENCE_SIZE
from sitl.physics.plant import Plant

pytestmark = pytest.mark.faults

SCENARIO = load_scenario("paper")
INDEX = list(SCENARIO.mass_ratios).index(1.0) if 1.0 in SCENARIO.mass_ratios else 0
CONTROLLERS = ["wang_su_paper", "wang_su_repaired", "se3", "backstepping"]
G = 9.81
COUNTS = {"wire_rejected": 0, "plant_refused": 0, "autopilot_held": 0, "controller_steps": 0}
BAD = [math.nan, math.inf, -math.inf]


# ------------------------------------------------------------------- wire
def test_wire_rejects_every_non_finite_state_and_command_slot():
    x = np.zeros(16)
    good = wire.StateMsg(1, 0.5, x).encode()
    assert wire.StateMsg.decode(good).seq == 1
    for slot in range(17):  # t, then x[0..15]
        for bad in BAD:
            vals = [0.5] + [0.0] * 16
            vals[slot] = bad
            buf = wire.encode_state(1, vals[0], np.array(vals[1:]), False)
            with pytest.raises(wire.WireError):
                wire.StateMsg.decode(buf)
            with pytest.raises(wire.WireError):
                wire.decode(buf)
            COUNTS["wire_rejected"] += 1
    head = wire.CommandMsg(0, 0.0, 0.0, (0.0, 0.0, 0.0)).encode()[:4]
    for slot in range(5):  # t, thrust, torque x y z
        for bad in BAD:
            vals = [0.0, 39.0, 0.0, 0.0, 0.0]
            vals[slot] = bad
            buf = head + struct.pack("<Qd4d", 7, *vals)
            with pytest.raises(wire.WireError):
                wire.CommandMsg.decode(buf)
            COUNTS["wire_rejected"] += 1
    # A huge-but-finite pair that overflows a sum is refused too (the check sums the values).
    with pytest.raises(wire.WireError):
        wire.CommandMsg.decode(head + struct.pack("<Qd4d", 7, 0.0, 1.7e308, 1.7e308, 0.0, 0.0))


# ------------------------------------------------------------------ plant
@pytest.mark.parametrize("where", range(4))
@pytest.mark.parametrize("bad", BAD)
def test_plant_refuses_a_non_finite_command_and_keeps_its_state(where, bad):
    plant = Plant(SCENARIO.vehicle, ground=None)
    plant.step(plant.x[12], np.zeros(3), n=10)
    before, t = plant.x, plant.t
    cmd = [float(plant.x[12]), 0.0, 0.0, 0.0]
    cmd[where] = bad
    with pytest.raises(ValueError):
        plant.step(cmd[0], np.array(cmd[1:]), n=5)
    COUNTS["plant_refused"] += 1
    assert np.array_equal(plant.x, before) and plant.t == t
    plant.step(before[12], np.zeros(3), n=5)  # and it goes on
    assert np.all(np.isfinite(plant.x))


# -------------------------------------------------------------- autopilot
class _Poisoned:
    """A real controller whose output turns NaN on request (the fault injected)."""

    def __init__(self, inner):
        self.inner = inner
        self.poison = False

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def update(self, t, x, ref):
        thrust, torque = self.inner.update(t, x, ref)
        if self.poison:
            return math.nan, np.array([0.0, math.inf, 0.0])
        return thrust, torque


def _hover_state(z=-5.0):
    x = np.zeros(16)
    x[2] = z
    x[12] = SCENARIO.vehicle.mass * G
    return x


def test_autopilot_holds_on_non_finite_state_and_non_finite_controller_output():
    from controller.autopilot.manager import Autopilot
    from controller.model.enums import Severity

    inner = make_controller(SCENARIO, "wang_su_repaired", INDEX)
    ctl = _Poisoned(inner)
    ap = Autopilot(ctl, SCENARIO.nominal(INDEX))
    plant = Plant(SCENARIO.vehicle, ground=None, x0=_hover_state())
    seq, dt = 0, 0.002
    for _ in range(200):
        thrust, torque = ap.step(seq, plant.t, plant.x, False)
        plant.step(thrust, torque, n=2)
        seq += 1
    last = ap.step(seq, plant.t, plant.x, False)
    assert math.isfinite(last[0])
    # Non-finite state: the last command is held.
    for bad in BAD:
        x = plant.x
        x[7] = bad
        out = ap.step(seq + 1, plant.t + dt, x, False)
        assert out[0] == last[0] and np.array_equal(out[1], last[1])
        COUNTS["autopilot_held"] += 1
    # Non-finite controller output: held too, and the plant never sees it.
    ctl.poison = True
    for k in range(5):
        out = ap.step(seq + 2 + k, plant.t, plant.x, False)
        assert math.isfinite(out[0]) and np.all(np.isfinite(out[1]))
        plant.step(out[0], out[1], n=2)
        COUNTS["autopilot_held"] += 1
    texts = [e.text for e in ap.drain_events() if e.severity == Severity.ERROR]
    assert any("non-finite" in t for t in texts)
    assert np.all(np.isfinite(plant.x))


# ------------------------------------------------- controllers, singularities
class _Ref(Trajectory):
    """A reference given as a function of t (18-vector)."""

    def __init__(self, f):
        self.f = f

    def sample(self, t):
        return self.f(t)


def _fly(name, traj, x0, seconds, dt=0.002):
    ctl = make_controller(SCENARIO, name, INDEX)
    plant = Plant(SCENARIO.vehicle, ground=None, x0=x0)
    ctl.reset(0.0, plant.x)
    out = []
    sig = []
    for k in range(int(round(seconds / dt))):
        t = k * dt
        thrust, torque = ctl.update(t, plant.x, traj.sample(t))
        out.append((thrust, *torque))
        plant.step(thrust, np.asarray(torque, dtype=float), n=round(dt / plant.dt))
        sig.append(np.linalg.norm(plant.x[6:9]))
        COUNTS["controller_steps"] += 1
    return np.array(out), plant.x, np.array(sig)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_yawing_through_the_shadow_switch_stays_finite(name):
    """Yaw reference ramping 0 -> 1.5 pi: the attitude passes |sigma| = 1 (half a turn)."""

    def ref(t):
        r = np.zeros(REFERENCE_SIZE)
        r[REF_POS] = (0.0, 0.0, -5.0)
        r[REF_YAW] = min(t, 3.0) * 0.5 * math.pi
        r[REF_YAW + 1] = 0.5 * math.pi if t < 3.0 else 0.0
        return r

    cmds, x, sig = _fly(name, _Ref(ref), _hover_state(), 5.0)
    assert np.all(np.isfinite(cmds)) and np.all(np.isfinite(x))
    assert sig.max() <= 1.0 + 1e-9  # the plant keeps the short set: the switch did happen or never had to
    assert abs(x[2] + 5.0) < 2.0  # still flying about where it should


@pytest.mark.parametrize("name", CONTROLLERS)
@pytest.mark.parametrize("sign", [-1.0, 1.0])
def test_state_either_side_of_the_shadow_switch_gives_finite_commands(name, sign):
    """The same attitude as sigma and as its shadow (|sigma| slightly above/below 1)."""
    ctl = make_controller(SCENARIO, name, INDEX)
    x = _hover_state()
    s = np.array([0.0, 0.0, 1.0 + sign * 1e-9])
    for sigma in (s, -s / float(s @ s)):
        x[6:9] = sigma
        ctl.reset(0.0, x)
        r = np.zeros(REFERENCE_SIZE)
        r[REF_POS] = (0.0, 0.0, -5.0)
        for k in range(20):
            thrust, torque = ctl.update(0.002 * k, x, r)
            assert math.isfinite(thrust) and np.all(np.isfinite(torque)), (sigma, thrust, torque)
            COUNTS["controller_steps"] += 1


@pytest.mark.parametrize("name", CONTROLLERS)
@pytest.mark.parametrize("acc_down, label", [(G, "thrust vector near zero"), (G * (1 + 1e-9), "just past zero"),
                                             (2 * G, "pointing up")])
def test_near_singular_desired_attitude_stays_finite(name, acc_down, label):
    """A reference acceleration that needs no thrust (free fall) or thrust pointing up (inverted)."""

    def ref(t):
        r = np.zeros(REFERENCE_SIZE)
        r[REF_POS] = (0.0, 0.0, -50.0 + 0.5 * acc_down * min(t, 0.5) ** 2)
        r[REF_VEL.start + 2] = acc_down * min(t, 0.5)  # velocity down
        r[REF_ACC.start + 2] = acc_down if t < 0.5 else 0.0
        return r

    cmds, x, _ = _fly(name, _Ref(ref), _hover_state(-50.0), 0.8)
    assert np.all(np.isfinite(cmds)), label
    assert np.all(np.isfinite(x)), label


@pytest.mark.parametrize("delta", [np.zeros(3), np.array([0.0, 0.0, 1e-12]), np.array([0.0, 0.0, -30.0]),
                                   np.array([1e-9, 0.0, -30.0]), np.array([0.0, 1e-12, -1e-300]),
                                   np.array([1e3, -1e3, -1e-6])])
def test_desired_attitude_kernel_at_the_singular_thrust_vectors(delta):
    out = desired_attitude(delta, np.array([1.0, -2.0, 3.0]), np.array([0.5, 0.5, -0.5]))
    for part in out if isinstance(out, tuple) else (out,):
        assert np.all(np.isfinite(np.asarray(part, dtype=float)))


def test_mrp_shadow_is_the_same_attitude():
    s = np.array([0.3, -0.8, 0.9])
    sh = mrp.shadow(s)
    assert np.linalg.norm(sh) <= 1.0 and np.allclose(mrp.dcm(s), mrp.dcm(sh), atol=1e-12)


# ------------------------------------------------------------ real processes
def test_forged_non_finite_state_never_reaches_mavlink(tmp_path):
    """A real adapter process; the vehicle side is the scripted stub of tests/link_harness.py over real zenoh.

    The stub is the only source of states, so what the adapter shows is known:
    a finite state (x = 123 m) shows up; then every good state is followed by
    48 non-finite ones (NaN, +inf, -inf in each slot), and the telemetry keeps
    showing the good state, with no non-finite number anywhere.
    """
    from link_harness import LinkRig

    r = LinkRig(tmp_path, stub=True)
    try:
        put = lambda x: r.stub.sim_session.put(r.stub.keys.telemetry, wire.encode_state(7, 1.0, x, False))  # noqa: E731
        marker = np.zeros(16)
        marker[0], marker[2] = 123.0, -4.0
        marker[6] = 0.1
        deadline = time.monotonic() + 5.0
        probe = None
        while probe is None and time.monotonic() < deadline:
            put(marker)
            probe = r.gcs.wait("LOCAL_POSITION_NED", 0.05, lambda m: abs(m.x - 123.0) < 1e-3)
        assert probe is not None
        forged = 0
        seen = []
        r.gcs.drain()
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            put(marker)  # the simulator's rate of good states, each followed by a burst of bad ones
            for slot in range(16):
                for bad in BAD:
                    x = marker.copy()
                    x[slot] = bad
                    put(x)
                    forged += 1
            m = r.gcs.wait(["ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
                            "VFR_HUD"], 0.02)
            if m is not None:
                seen.append(m)
        print(f"\nforged {forged} non-finite StateMsg; {len(seen)} telemetry messages checked")
        COUNTS["forged_states"] = forged
        assert len(seen) > 10
        for m in seen:
            for k, v in m.to_dict().items():
                if isinstance(v, float):
                    assert math.isfinite(v), (m.get_type(), k, v)
        pos = [m for m in seen if m.get_type() == "LOCAL_POSITION_NED"]
        assert pos and all(abs(m.x - 123.0) < 1e-3 and abs(m.z + 4.0) < 1e-3 for m in pos)  # still the last good one
        assert r.proc.alive and "Traceback" not in r.log_text()
    finally:
        r.close()


def test_zz_counts():
    print(f"\nnumeric faults injected: {COUNTS}")
