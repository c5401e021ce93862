"""controller/autopilot/modes/follow.py: AUTO.FOLLOW_TARGET on the Autopilot and the plant, on simulated time.

The target's FOLLOW_TARGET samples go in as the link publishes them
(:class:`~controller.transport.wire.FollowTargetMsg` through
``Autopilot.handle_setpoint``); what the vehicle did is read from the plant.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from autopilot_sim import Sim, airborne_sim

from controller.autopilot.modes.follow import STALE_S, TargetEstimator
from controller.autopilot.settings import FlightSettings
from controller.math.mrp import to_euler
from controller.model.enums import Command, Mode, Result
from controller.params import param_table
from controller.transport.wire import FollowTargetMsg, ParamOp, ParamRequest

FEED_S = 0.1  # s: the target streams at 10 Hz


def _set(sim, **params) -> None:
    for name, value in params.items():
        assert sim.ap.handle_param(ParamRequest(ParamOp.SET, name, value)).result == Result.ACCEPTED, name


def _follow(sim) -> None:
    assert sim.cmd(Command.SET_MODE, p1=float(Mode.FOLLOW)).result == Result.ACCEPTED
    assert sim.ap.mode == Mode.FOLLOW


def _yaw(x) -> float:
    return float(to_euler(np.ascontiguousarray(x[6:9]))[2])


def _fly(sim, seconds: float, target=None):
    """Run ``seconds``, streaming ``target(t) -> (pos_ned, vel_ned)`` every FEED_S (None: nothing streamed);
    the (t, x, target position, target velocity) after each FEED_S."""
    out = []
    for _ in range(int(round(seconds / FEED_S))):
        if target is not None:
            p, v = target(sim.plant.t)
            sim.ap.handle_setpoint(FollowTargetMsg(tuple(map(float, p)), tuple(map(float, v))))
        sim.run(FEED_S)
        t = sim.plant.t
        p, v = target(t) if target is not None else (None, None)
        out.append((t, sim.plant.x.copy(), p, v))
    return out


def _geometry(x, p, v):
    """Horizontal distance to the target, height above it, heading error to it (deg), and the vehicle's angle
    round the target from the target's course (deg, clockwise)."""
    d = np.asarray(p[0:2]) - x[0:2]
    facing = math.degrees(math.remainder(math.atan2(d[1], d[0]) - _yaw(x), 2.0 * math.pi))
    around = math.degrees(math.remainder(math.atan2(-d[1], -d[0]) - math.atan2(v[1], v[0]), 2.0 * math.pi))
    return float(np.linalg.norm(d)), float(p[2] - x[2]), facing, around


def straight(start=(0.0, 0.0), vel=(0.0, 2.0), down=0.0):
    def target(t):
        return (np.array([start[0] + vel[0] * t, start[1] + vel[1] * t, down]), np.array([vel[0], vel[1], 0.0]))
    return target


# ------------------------------------------------------------------ PX4's parameters
def test_px4s_follow_parameters_names_defaults_ranges_and_units():
    specs = {p.name: p for p in param_table(FlightSettings)}
    s = FlightSettings()
    want = {"FLW_TGT_HT": (s.follow_height, 8.0, 8.0, "m"), "FLW_TGT_DST": (s.follow_distance, 8.0, 1.0, "m"),
            "FLW_TGT_FA": (s.follow_angle, 180.0, -180.0, "deg"), "FLW_TGT_RS": (s.follow_responsiveness, 0.1, 0.0, ""),
            "FLW_TGT_ALT_M": (s.follow_alt_mode, 0.0, 0.0, ""), "FLW_TGT_MAX_VEL": (s.follow_max_vel, 5.0, 0.0, "m/s")}
    for name, (value, default, lo, unit) in want.items():
        assert value == default and specs[name].lo == lo and specs[name].unit == unit, name
    assert specs["FLW_TGT_FA"].hi == 180.0 and specs["FLW_TGT_RS"].hi == 1.0 and specs["FLW_TGT_MAX_VEL"].hi == 20.0
    assert specs["FLW_TGT_ALT_M"].integer and specs["FLW_TGT_ALT_M"].hi == 2.0
    sim = Sim()
    assert sim.ap.handle_param(ParamRequest(ParamOp.SET, "FLW_TGT_HT", 5.0)).result != Result.ACCEPTED  # PX4's 8 m min
    assert sim.ap.settings.follow_height == 8.0


# ------------------------------------------------------------------ the estimator (PX4's TargetEstimator)
def _estimate(samples, until: float, rs: float = 0.1, period: float = 0.02) -> TargetEstimator:
    """Run the estimator every ``period`` to ``until`` on ``samples``: (t_arrived, pos, vel), in order."""
    est, k, latest = TargetEstimator(), 0, None
    for i in range(int(round(until / period)) + 1):
        t = i * period
        while k < len(samples) and samples[k][0] <= t + 1e-12:
            latest, k = samples[k], k + 1
        est.update(t, None if latest is None else (latest[0], np.asarray(latest[1]), np.asarray(latest[2])), rs)
    return est


def test_the_estimate_tracks_a_moving_target_and_fuses_positions_at_most_every_half_second():
    samples = [(0.1 * k, (2.0 * 0.1 * k, 0.0, 0.0), (2.0, 0.0, 0.0)) for k in range(100)]
    est = _estimate(samples, 9.9)
    assert est.valid and est.pos == pytest.approx((19.8, 0.0, 0.0), abs=0.05)
    assert est.vel == pytest.approx((2.0, 0.0, 0.0), abs=0.02)
    assert est.last_sample_t == pytest.approx(9.9)
    assert est._pos_fused_t - 9.9 <= 0.0 and 9.9 - est._pos_fused_t <= 0.5 + 1e-9  # one position fusion per 0.5 s


def test_responsiveness_lower_follows_a_jump_sooner():
    jump = [(0.1 * k, (0.0 if k < 10 else 10.0, 0.0, 0.0), (0.0, 0.0, 0.0)) for k in range(40)]
    quick, slow = _estimate(jump, 2.2, rs=0.1), _estimate(jump, 2.2, rs=0.8)
    assert abs(quick.pos[0] - 10.0) < abs(slow.pos[0] - 10.0)
    assert abs(quick.pos[0] - 10.0) < 1.5 and abs(slow.pos[0] - 10.0) > 3.0


def test_a_stale_estimate_goes_on_for_3s_then_stands_at_its_last_prediction():
    samples = [(0.1 * k, (0.0, 2.0 * 0.1 * k, 0.0), (0.0, 2.0, 0.0)) for k in range(51)]  # to t = 5 s, 2 m/s east
    going = _estimate(samples, 5.0 + STALE_S - 0.1)
    assert going.vel[1] == pytest.approx(2.0, abs=0.05) and going.pos[1] == pytest.approx(10.0 + 2.0 * 2.9, abs=0.1)
    stood = _estimate(samples, 5.0 + STALE_S + 5.0)
    assert stood.valid and np.all(stood.vel == 0.0) and np.all(stood.acc == 0.0)
    assert stood.pos[1] == pytest.approx(10.0 + 2.0 * STALE_S, abs=0.1)  # where it was predicted when it went stale


# ------------------------------------------------------------------ entry and the join
def test_entered_without_a_target_it_holds_then_goes_behind_the_first_target_facing_it():
    sim = airborne_sim(8.0)
    x0 = sim.plant.x.copy()
    _follow(sim)  # accepted with no target yet, as PX4 (MAVSDK streams only once the mode shows)
    held = _fly(sim, 3.0)
    assert max(float(np.linalg.norm(x[0:3] - x0[0:3])) for _, x, _, _ in held) < 0.1
    assert abs(math.remainder(_yaw(held[-1][1]) - _yaw(x0), 2 * math.pi)) < 0.02
    standing = straight(start=(20.0, 0.0), vel=(0.0, 0.0))  # a standing target: course north, behind is south
    seen = _fly(sim, 15.0, standing)
    x = seen[-1][1]
    assert x[0:3] == pytest.approx((12.0, 0.0, -8.0), abs=0.15)  # FLW_TGT_DST 8 south of it, FLW_TGT_HT 8 up
    assert abs(_geometry(x, *seen[-1][2:])[2]) < 2.0  # facing it
    assert sim.ap.active_mode.phase(sim.plant.t) == "follow"


def test_more_than_3m_below_the_follow_height_it_climbs_first_holding_its_place():
    sim = airborne_sim(3.0)
    _set(sim, FLW_TGT_HT=10.0)
    x0 = sim.plant.x.copy()
    _follow(sim)
    seen = _fly(sim, 12.0, straight(start=(15.0, 15.0), vel=(0.0, 0.0)))
    climbing = [x for _, x, _, _ in seen if -x[2] < 6.5]
    assert len(climbing) > 10 and max(float(np.linalg.norm(x[0:2] - x0[0:2])) for x in climbing) < 0.2
    assert -seen[-1][1][2] == pytest.approx(10.0, abs=0.1)


# ------------------------------------------------------------------ following
@pytest.mark.parametrize("angle, side", [(90.0, 90.0), (-90.0, -90.0), (180.0, 180.0)])
def test_the_follow_angle_is_from_the_targets_course_clockwise(angle, side):
    sim = airborne_sim(8.0)
    _set(sim, FLW_TGT_FA=angle, FLW_TGT_DST=6.0)
    _follow(sim)
    east = straight(start=(0.0, 10.0), vel=(0.0, 2.0))  # along east: right of it is south
    seen = _fly(sim, 20.0, east)
    for t, x, p, v in seen[-50:]:
        dist, height, facing, around = _geometry(x, p, v)
        assert dist == pytest.approx(6.0, abs=0.2) and height == pytest.approx(8.0, abs=0.1)
        assert abs(facing) < 3.0 and abs(math.remainder(math.radians(around - side), 2 * math.pi)) < math.radians(3)


def test_with_flw_tgt_alt_m_2_the_height_is_above_the_target():
    sim = airborne_sim(8.0)
    _set(sim, FLW_TGT_ALT_M=2.0)
    _follow(sim)
    seen = _fly(sim, 15.0, straight(start=(10.0, 0.0), vel=(0.0, 0.0), down=-4.0))  # 4 m above home
    assert -seen[-1][1][2] == pytest.approx(12.0, abs=0.1)
    _set(sim, FLW_TGT_ALT_M=0.0)
    seen = _fly(sim, 10.0, straight(start=(10.0, 0.0), vel=(0.0, 0.0), down=-4.0))
    assert -seen[-1][1][2] == pytest.approx(8.0, abs=0.1)


@pytest.mark.slow
def test_a_target_circling_at_2ms_is_followed_a_lap_at_the_distance_and_height_facing_it():
    radius, speed = 15.0, 2.0
    w = speed / radius

    def circle(t):
        a = w * t
        return (np.array([radius * math.sin(a), radius * (1.0 - math.cos(a)), 0.0]),
                np.array([speed * math.cos(a), speed * math.sin(a), 0.0]))

    sim = airborne_sim(10.0)
    _set(sim, FLW_TGT_HT=10.0, FLW_TGT_DST=6.0, FLW_TGT_FA=135.0)
    _follow(sim)
    _fly(sim, 15.0, circle)  # joins
    lap = _fly(sim, 2.0 * math.pi / w, circle)
    g = np.array([_geometry(x, p, v) for _, x, p, v in lap])
    print(f"over a lap: distance {g[:, 0].min():.2f} .. {g[:, 0].max():.2f} m, height {g[:, 1].min():.2f} .. "
          f"{g[:, 1].max():.2f} m, facing within {np.abs(g[:, 2]).max():.2f} deg, angle {g[:, 3].min():.1f} .. "
          f"{g[:, 3].max():.1f} deg")
    assert np.all(np.abs(g[:, 0] - 6.0) < 0.5) and np.all(np.abs(g[:, 1] - 10.0) < 0.2)
    assert np.all(np.abs(g[:, 2]) < 5.0)
    assert np.all(np.abs(g[:, 3] - 135.0) < 15.0)  # the orbit angle lags the turning course (PX4's braking curve)


# ------------------------------------------------------------------ losing the stream
def test_losing_the_stream_follows_the_estimate_3s_then_holds_by_it_in_follow():
    sim = airborne_sim(8.0)
    _follow(sim)
    east = straight(start=(0.0, 10.0), vel=(0.0, 2.0))
    seen = _fly(sim, 20.0, east)
    t_lost = seen[-1][0]
    last = east(t_lost - FEED_S)[0]  # the last FOLLOW_TARGET sent
    x_lost = seen[-1][1].copy()
    going = _fly(sim, STALE_S - 0.5)
    assert going[-1][1][1] - x_lost[1] > 2.0 * (STALE_S - 1.0)  # still following the predicted target east
    rest = _fly(sim, 15.0)
    assert sim.ap.mode == Mode.FOLLOW  # no failsafe, no mode change (PX4)
    assert any("follow target lost" in text for text in sim.texts)
    frozen = last + np.array([0.0, 2.0 * STALE_S, 0.0])  # where the estimate stood still
    for _, x, _, _ in rest[-30:]:
        assert x[0:3] == pytest.approx((frozen[0], frozen[1] - 8.0, -8.0), abs=0.3)  # behind it, at rest
        assert np.linalg.norm(x[3:6]) < 0.05
        assert abs(math.degrees(math.remainder(_yaw(x) - math.pi / 2.0, 2 * math.pi))) < 2.0  # facing it (east)
    back = straight(start=(frozen[0] + 10.0, frozen[1]), vel=(0.0, 0.0), )
    seen = _fly(sim, 15.0, lambda t: back(0.0))
    assert any("FOLLOW_TARGET again" in text for text in sim.texts)
    assert _geometry(seen[-1][1], *seen[-1][2:])[0] == pytest.approx(8.0, abs=0.2)


# ------------------------------------------------------------------ the table's cells
def test_disarmed_it_is_shown_but_arming_is_refused_and_on_the_ground_it_is_refused():
    sim = Sim()
    sim.run(0.1)
    assert sim.cmd(Command.SET_MODE, p1=float(Mode.FOLLOW)).result == Result.ACCEPTED
    assert sim.ap.shown_mode == Mode.FOLLOW and sim.ap.mode == Mode.DISARMED
    assert sim.cmd(Command.ARM).result == Result.TEMPORARILY_REJECTED  # PX4's mode_req_prevent_arming
    assert sim.cmd(Command.SET_MODE, p1=float(Mode.HOLD)).result == Result.ACCEPTED
    assert sim.cmd(Command.ARM).result == Result.ACCEPTED
    r = sim.cmd(Command.SET_MODE, p1=float(Mode.FOLLOW))
    assert r.result == Result.TEMPORARILY_REJECTED and "not flying" in r.text and sim.ap.mode == Mode.ARMED


def test_without_a_position_estimate_it_is_refused():
    sim = airborne_sim(5.0)
    sim.ap.ctx.position_valid = False
    r = sim.cmd(Command.SET_MODE, p1=float(Mode.FOLLOW))
    assert r.result == Result.TEMPORARILY_REJECTED and sim.ap.mode != Mode.FOLLOW
