"""controller.estimation.ekf on the paper spiral with PX4's sensor noise: errors, NEES, a GPS outage, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2

from controller.estimation.ekf import Ekf, EkfConfig
from controller.model import measurements as M
from controller.scenario import load_scenario, make_controller, make_trajectory
from sitl.physics.plant import Plant
from sitl.physics.world import World
from sitl.paper_noise import EkfWatch as Watched
from sitl.runtime.inprocess import fly_in_process
from sitl.sensors.gps import GpsParams
from sitl.sensors.suite import SensorConfig

SC = load_scenario("paper")
NEES_BOUNDS = chi2.ppf([0.025, 0.975], 9)  # one run, 9 degrees of freedom: 2.70 .. 19.02


def spiral(duration: float, seed: int, gps: GpsParams = GpsParams()):
    world = World(Plant.from_scenario(SC), sensors=SensorConfig(gps=gps), seed=seed)
    est = Watched(Ekf())
    log = fly_in_process(world, make_controller(SC, "wang_su_repaired", 1), make_trajectory(SC), duration, SC.control_dt,
              estimator=est)
    return log, est, world


@pytest.fixture(scope="module")
def flight():
    return spiral(40.0, seed=21)


def test_errors_and_consistency_on_the_paper_spiral(flight):
    log, est, _ = flight
    err = np.array(est.err)
    nees = np.array(est.nees)
    rms_pos = np.sqrt(np.mean(err[:, 0:3] ** 2, axis=0))
    rms_att = np.degrees(np.sqrt(np.mean(err[:, 6:9] ** 2, axis=0)))
    inside = np.mean((nees >= NEES_BOUNDS[0]) & (nees <= NEES_BOUNDS[1]))
    print(f"\nEKF on the spiral, 40 s: position error RMS {rms_pos.round(4).tolist()} m, attitude error RMS "
          f"{rms_att.round(3).tolist()} deg; NEES mean {nees.mean():.2f} (9 dof), {100 * inside:.1f} % inside "
          f"[{NEES_BOUNDS[0]:.2f}, {NEES_BOUNDS[1]:.2f}]; stats {est.ekf.stats}")
    assert np.all(rms_pos < 0.10) and np.all(rms_att < 1.0)
    assert inside >= 0.85  # "most of the run"
    assert 6.0 < nees.mean() < 12.0
    assert est.ekf.stats["numeric_restores"] == 0 and est.ekf.stats["gps_rejected"] == 0
    assert np.all(np.isfinite(log.x))


def test_biases_are_learnt(flight):
    _, est, world = flight
    true = world.imu_bias
    np.testing.assert_allclose(est.ekf.gyro_bias, true[0:3], atol=1e-3)  # rad/s
    assert abs(est.ekf.accel_bias[2] - true[5]) < 0.02  # m/s^2: the vertical one is observable at once


def test_a_10_s_gps_outage_degrades_and_recovers():
    log, est, _ = spiral(45.0, seed=22, gps=GpsParams(outages=((20.0, 10.0),)))
    t = np.array(est.t)
    err = np.linalg.norm(np.array(est.err)[:, 0:2], axis=1)  # horizontal position error, m
    sd = np.array(est.sd)[:, 0]
    # PX4 EKF2 starts GNSS fusion again after 5 s of good samples (gps_checks_passing): from t = 35 s
    before = err[(t > 15) & (t < 20)].max()
    during = err[(t > 20) & (t < 30)].max()
    after = err[t > 36].max()
    print(f"\nhorizontal position error: before {before:.3f} m, worst in the outage {during:.3f} m, "
          f"6 s after it {after:.3f} m; its 1-sigma {sd[t < 20].max():.3f} -> {sd[(t > 20) & (t < 30)].max():.3f} "
          f"-> {sd[t > 36].max():.3f} m")
    assert during > before  # degrades...
    assert during < 3.0  # ...without a divergence...
    assert after < 0.3  # ...and recovers
    assert sd[(t > 20) & (t < 30)].max() > 3 * sd[t < 20].max() and sd[t > 36].max() < 0.2
    nees = np.array(est.nees)
    assert np.mean((nees[t > 36] >= NEES_BOUNDS[0]) & (nees[t > 36] <= NEES_BOUNDS[1])) > 0.7
    assert np.all(np.isfinite(log.x)) and est.ekf.stats["numeric_restores"] == 0


def _blocks(seconds: float, seed: int = 0):
    world = World(Plant.from_scenario(SC), sensors=SensorConfig(), seed=seed)
    out = []
    T = SC.vehicle.hover_thrust
    for _ in range(int(seconds / 0.002)):
        out.append((world.t, world.x, world.measurements.copy()))
        world.step(T, np.zeros(3), 2)
    return out


@pytest.mark.parametrize("where", ["gyro", "accel", "imu_time", "gps", "baro", "mag"])
def test_a_non_finite_measurement_is_dropped_and_counted_never_propagated(where):
    blocks = _blocks(1.0)
    clean, dirty = Ekf(), Ekf()
    t0, x0, _ = blocks[0]
    clean.reset(t0, x0)
    dirty.reset(t0, x0)
    hit = 0
    for k, (t, x, meas) in enumerate(blocks):
        clean.update(t, x, meas)
        bad = meas.copy()
        flags = int(meas[M.M_FLAGS])
        if where in ("gyro", "accel", "imu_time") and k % 50 == 10:
            o = M.M_IMU + {"gyro": 1, "accel": 5, "imu_time": 0}[where]
            bad[o] = np.nan if k % 100 == 10 else np.inf
            hit += 1
        elif where == "gps" and flags & M.NEW_GPS:
            bad[M.M_GPS + 2] = np.nan
            hit += 1
        elif where == "baro" and flags & M.NEW_BARO and k > 0:
            bad[M.M_BARO + M.B_PRESSURE] = np.inf
            hit += 1
        elif where == "mag" and flags & M.NEW_MAG:
            bad[M.M_MAG + 3] = -np.inf
            hit += 1
        b = dirty.update(t, x, bad)
        assert np.all(np.isfinite(b)), (where, k)
    stat = {"gyro": "imu_dropped", "accel": "imu_dropped", "imu_time": "imu_dropped"}.get(where, f"{where}_dropped")
    assert hit > 0 and dirty.stats[stat] == hit
    assert np.all(np.isfinite(dirty.covariance)) and dirty.stats["numeric_restores"] == 0
    err = np.linalg.norm(dirty.estimate[0:3] - clean.estimate[0:3])
    assert err < 0.5  # a few samples short, the same vehicle


def test_the_true_state_is_never_read_after_reset():
    blocks = _blocks(0.5, seed=4)
    a, b = Ekf(), Ekf()
    t0, x0, _ = blocks[0]
    a.reset(t0, x0)
    b.reset(t0, x0)
    nan = np.full(16, np.nan)
    for t, x, meas in blocks:
        ea = a.update(t, x, meas).copy()
        eb = b.update(t, nan, meas)
        assert np.array_equal(ea, eb)


def test_refuses_a_state_without_sensors_and_bad_configuration():
    e = Ekf()
    e.reset(0.0, SC.initial_state)
    with pytest.raises(ValueError, match="--sensors"):
        e.update(0.002, SC.initial_state, None)
    with pytest.raises(ValueError):
        e.reset(0.0, np.full(16, np.nan))
    for field, value in (("gyro_noise", math.nan), ("gps_pos_noise_h", 0.0), ("accel_bias_noise", -1.0),
                         ("mag_noise", (0.02, math.inf, 0.02))):
        with pytest.raises(ValueError, match=f"EkfConfig.{field}"):
            EkfConfig(**{field: value})


def test_defaults_are_the_simulated_sensors():
    from sitl.sensors.barometer import BaroParams
    from sitl.sensors.imu import AccelParams, GyroParams
    from sitl.sensors.magnetometer import MagParams

    c, g, a, gp = EkfConfig(), GyroParams(), AccelParams(), GpsParams()
    assert (c.gyro_noise, c.gyro_bias_noise, c.gyro_bias_init) == (g.noise_density, g.bias_random_walk,
                                                                   g.turn_on_bias_sigma)
    assert (c.accel_noise, c.accel_bias_noise, c.accel_bias_init) == (a.noise_density, a.bias_random_walk,
                                                                      a.turn_on_bias_sigma)
    assert (c.gps_pos_noise_h, c.gps_pos_noise_v, c.gps_vel_noise) == (gp.noise_h, gp.noise_v, gp.vel_noise)
    assert c.baro_noise == BaroParams().noise_sigma and c.mag_noise == MagParams().noise_sigma


# ---- the bound the estimate keeps to the truth while the sensors are healthy ------------------------------
# The position error e = p - p_hat against the filter's own covariance P_pos: e^T P_pos^-1 e is chi-square
# with 3 degrees of freedom for a consistent filter. Bound: at every control period below its 1 - 1e-4 quantile
# (21.1; the error is correlated over about a second, so a flight is some 50 independent looks: a consistent
# filter crosses it in about 1 flight of 200), and a mean within [1.5, 4.5] around the 3 expected.
POS_NEES_MAX = chi2.ppf(1.0 - 1e-4, 3)


def _position_nees(sim) -> np.ndarray:
    a = sim.arrays()
    e = a["x"][:, 0:3] - a["xe"][:, 0:3]
    return np.array([ei @ np.linalg.solve(Pi, ei) for ei, Pi in zip(e, a["P"])]), np.abs(e).max()


def _check_bound(sim, what: str) -> None:
    q, worst = _position_nees(sim)
    print(f"\n{what}: position NEES mean {q.mean():.2f}, max {q.max():.2f} (bound {POS_NEES_MAX:.1f}), "
          f"worst error {worst:.3f} m over {len(q)} periods, {sim.world.touchdowns} touchdowns")
    assert q.max() < POS_NEES_MAX and 1.5 < q.mean() < 4.5


def test_the_estimate_keeps_its_covariance_bound_over_a_takeoff_a_hold_and_a_landing():
    from controller.model.enums import Command, Mode
    from ekf_sim import EkfSim

    sim = EkfSim(seed=1, every=1)
    sim.run(0.1)
    sim.cmd(Command.ARM)
    sim.cmd(Command.TAKEOFF, p1=5.0)
    assert sim.run(30.0, until=lambda s: s.ap.mode == Mode.HOLD)
    sim.run(5.0)
    sim.cmd(Command.LAND)
    assert sim.run(30.0, until=lambda s: s.ap.mode == Mode.DISARMED)
    _check_bound(sim, "takeoff, hold, landing")


def test_the_estimate_keeps_its_covariance_bound_over_the_goto_sequence():
    """MAVSDK's goto.py: takeoff, 1 s, Hold, DO_REPOSITION 190 m west and 20 m up, 25 s of it."""
    from controller.model.enums import Command, Mode
    from ekf_sim import EkfSim

    sim = EkfSim(seed=2, every=1)
    sim.run(0.1)
    sim.cmd(Command.ARM)
    sim.cmd(Command.TAKEOFF, p1=math.nan)
    sim.run(1.0)
    sim.cmd(Command.SET_MODE, p1=float(Mode.HOLD))
    sim.run(0.002)
    sim.cmd(Command.REPOSITION, p1=-1.0, p2=1.0, p3=0.0, p4=-190.0, p5=-20.0, p6=1.0)
    sim.run(25.0)
    assert sim.world.x[1] < -100.0 and sim.world.touchdowns == 0  # on its way west, in the air throughout
    _check_bound(sim, "the goto sequence")
