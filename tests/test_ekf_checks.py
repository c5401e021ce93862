"""The EKF's PX4 EKF2 checks, in process on the simulated sensors: zero-velocity update, resets, test ratios, validity.

Each test drives :class:`controller.estimation.ekf.Ekf` through its real
interface (``reset``, ``update(t, x, meas, landed)``, ``health``) on the
samples of a :class:`sitl.physics.world.World` resting on the ground (the
true state is never read by the filter), then checks what EKF2 would do.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controller.estimation import ekf_kernel as K
from controller.estimation.ekf import Ekf, EkfConfig
from controller.estimation.health import TRUTH
from controller.estimation.truth import TruthEstimator
from controller.model import measurements as M
from controller.params import param_table
from sitl.physics.world import World
from sitl.runtime.server import build_plant
from sitl.sensors.suite import SensorConfig

DT = 0.002


def _resting(seconds: float, ekf: Ekf, *, seed: int = 3, sensors: SensorConfig = SensorConfig(), dv=(0.0, 0.0, 0.0),
             landed: bool = False, tamper=None, every: float = 0.1):
    """A vehicle resting on the ground for ``seconds``; the filter started with velocity error ``dv`` (m/s).

    ``tamper(t, meas)`` may change a copy of each period's samples. Returns rows ``(t, error (9), health)``
    every ``every`` s.
    """
    w = World(build_plant(), sensors=sensors, seed=seed)
    x0 = w.x.copy()
    x0[3:6] += dv
    ekf.reset(w.t, x0)
    rows = []
    n_every = int(round(every / DT))
    for k in range(int(round(seconds / DT))):
        meas = w.measurements if tamper is None else tamper(w.t, w.measurements.copy())
        ekf.update(w.t, w.x, meas, landed=landed)
        if k % n_every == 0:
            rows.append((w.t, ekf.error_state(w.x), ekf.health()))
        w.step(0.0, np.zeros(3), 2)
    return rows


def _first(rows, pred) -> float:
    return next((t for t, e, h in rows if pred(e, h)), math.inf)


def test_the_zero_velocity_update_holds_a_landed_vehicle_without_gnss():
    """EKF2's zero-velocity update (ZeroVelocityUpdate.cpp): landed, no GNSS velocity fusion, every 200 ms."""
    no_gps = SensorConfig(gps=None)
    free, held = Ekf(), Ekf()
    a = _resting(30.0, free, sensors=no_gps, landed=False)
    b = _resting(30.0, held, sensors=no_gps, landed=True)
    err_free, err_held = a[-1][1], b[-1][1]
    print(f"\n30 s on the ground without GNSS: position error {np.round(err_free[0:3], 2)} m free, "
          f"{np.round(err_held[0:3], 3)} m with the zero-velocity update ({held.stats['zvu_fused']:.0f} updates)")
    assert free.stats["zvu_fused"] == 0 and not a[-1][2].cs_vehicle_at_rest
    # GNSS velocity fusion counts as on for reset_timeout_max after the last good sample: no update before
    assert held.stats["zvu_fused"] == pytest.approx((30.0 - K.RESET_TIMEOUT_MAX) / K.ZVU_PERIOD, abs=2)
    assert b[-1][2].cs_vehicle_at_rest and not b[-1][2].cs_gnss_vel
    assert np.linalg.norm(err_held[3:6]) < 0.1 and np.linalg.norm(err_free[3:6]) > 1.0
    assert np.linalg.norm(err_held[0:2]) < 1.0 < 10.0 < np.linalg.norm(err_free[0:2])


def test_no_zero_velocity_update_while_gnss_velocity_is_fused():
    ekf = Ekf()
    rows = _resting(5.0, ekf, landed=True)
    assert ekf.stats["zvu_fused"] == 0 and rows[-1][2].cs_gnss_vel
    assert np.linalg.norm(rows[-1][1][3:6]) < 0.1


def test_a_stop_the_accelerometer_never_felt_is_caught_and_reset():
    """The walk-away's mechanism: the filter believes 6 m/s east and 3 m/s down while the vehicle rests.

    EKF2: the vertical accelerometer is declared bad at once (height innovations and GNSS vertical velocity
    agree the INS falls) and the height follows the reference; the GNSS samples are rejected; the horizontal
    position is invalid EKF2_NOAID_TOUT after its last fusion, and reset to GNSS reset_timeout_max after it.
    """
    ekf = Ekf()
    rows = _resting(10.0, ekf, dv=(0.0, 6.0, 3.0))
    t_bad = _first(rows, lambda e, h: h.fs_bad_acc_vertical)
    t_invalid = _first(rows, lambda e, h: not h.xy_valid)
    t_reset = _first(rows, lambda e, h: h.xy_reset_counter > 0)
    t_vel_ok = _first(rows, lambda e, h: np.linalg.norm(e[3:6]) < 0.5)
    worst_z = max(abs(e[2]) for t, e, h in rows)
    print(f"\nbad vertical accelerometer at {t_bad:.1f} s, height error at most {worst_z:.2f} m; velocity within "
          f"0.5 m/s at {t_vel_ok:.1f} s; position invalid at {t_invalid:.1f} s, reset to GNSS at {t_reset:.1f} s")
    assert t_bad <= 0.4
    # the height is reset to the reference 0.5 s into the bad accelerometer, at its next sample (8 Hz): the
    # 3 m/s never walks away further than that
    assert worst_z < 3.0 * (t_bad + K.BAD_ACC_RESET_DELAY + 0.125)
    assert max(abs(e[2]) for t, e, h in rows if t > t_bad + 1.0) < 1.0
    assert any(h.reject_hor_vel for t, e, h in rows[:20]) and any(h.vel_test_ratio > 1 for t, e, h in rows[:20])
    last_pos_fusion = max(t for t, e, h in rows if t < 2.0 and h.since_gnss_pos < 0.15)
    cfg = ekf.config
    assert last_pos_fusion + cfg.noaid_timeout_s - 0.2 <= t_invalid <= last_pos_fusion + cfg.noaid_timeout_s + 0.3
    assert last_pos_fusion + K.RESET_TIMEOUT_MAX - 0.2 <= t_reset <= last_pos_fusion + K.RESET_TIMEOUT_MAX + 0.3
    t, err, h = rows[-1]
    assert h.xy_valid and h.global_valid and np.linalg.norm(err[0:2]) < 0.5 and np.linalg.norm(err[3:6]) < 0.2
    assert h.delta_xy[1] < -5.0  # the reset took the estimate back west, to the receiver


def test_a_gnss_offset_is_rejected_marks_the_position_invalid_and_is_reset_to():
    """Test ratios and validity against a bad measurement: GNSS position 50 m north from t = 2 s."""
    def offset(t, meas):
        if t >= 2.0 and meas[M.M_GPS + M.G_FIX] >= M.GPS_FIX_3D:
            meas[M.M_GPS + 1] += 50.0
        return meas

    ekf = Ekf()
    rows = _resting(12.0, ekf, tamper=offset)
    before = [h for t, e, h in rows if 1.0 < t < 2.0]
    assert all(h.xy_valid and h.pos_test_ratio < 1.0 for h in before)
    t_rejected = _first(rows, lambda e, h: h.pos_test_ratio > 1.0)
    t_eph = _first(rows, lambda e, h: h.eph > 40.0)
    t_invalid = _first(rows, lambda e, h: not h.xy_valid)
    t_reset = _first(rows, lambda e, h: h.xy_reset_counter > 0)
    print(f"\n50 m GNSS offset at 2 s: rejected at {t_rejected:.1f} s (ratio {max(h.pos_test_ratio for *_, h in rows):.0f}),"
          f" eph over 40 m at {t_eph:.1f} s, position invalid at {t_invalid:.1f} s, reset at {t_reset:.1f} s")
    assert 2.0 <= t_rejected <= 2.4
    during = [h for t, e, h in rows if t_rejected < t < t_reset]
    assert during and all(h.reject_hor_pos and h.vel_test_ratio < 1.0 for h in during)  # velocity still fused
    assert all(h.v_xy_valid for h in during)  # velocity aiding keeps the velocity valid, as EKF2
    assert t_eph <= t_rejected + K.NO_AID_TIMEOUT_MAX + 0.2  # the innovation floors eph after 1 s
    assert t_rejected + ekf.config.noaid_timeout_s - 0.3 <= t_invalid <= t_rejected + ekf.config.noaid_timeout_s + 0.2
    assert t_rejected + K.RESET_TIMEOUT_MAX - 0.3 <= t_reset <= t_rejected + K.RESET_TIMEOUT_MAX + 0.2
    t, err, h = rows[-1]
    assert h.xy_valid and h.delta_xy[0] == pytest.approx(50.0, abs=1.0) and err[0] == pytest.approx(-50.0, abs=1.0)


def test_a_stuck_barometer_is_faulted_while_gnss_height_carries_on():
    """EKF2 baro_height_control: failing for hgt_fusion_timeout_max while another height source works."""
    def stuck(t, meas):
        if t >= 1.0:
            meas[M.M_BARO + M.B_PRESSURE] -= 200.0 * (t - 1.0)  # the pressure says a 17 m/s climb
        return meas

    ekf = Ekf()
    rows = _resting(10.0, ekf, tamper=stuck)
    t_rejected = _first(rows, lambda e, h: h.baro_test_ratio > 1.0)
    t_fault = _first(rows, lambda e, h: h.cs_baro_fault)
    print(f"\nbarometer drifting from 1 s: rejected at {t_rejected:.1f} s, faulted at {t_fault:.1f} s")
    assert t_rejected < 1.5 and t_rejected + K.HGT_FUSION_TIMEOUT_MAX - 0.5 < t_fault < 1.0 + 7.0
    t, err, h = rows[-1]
    assert h.cs_baro_fault and not h.cs_baro_hgt and h.cs_gps_hgt and h.z_valid
    assert max(abs(e[2]) for t, e, h in rows) < 1.5


def test_a_magnetometer_offset_fails_its_test():
    def offset(t, meas):
        if t >= 1.0:
            meas[M.M_MAG + 1] += 0.3  # gauss
        return meas

    ekf = Ekf()
    rows = _resting(3.0, ekf, tamper=offset)
    assert all(h.mag_test_ratio < 1.0 for t, e, h in rows if t < 1.0)
    assert all(h.mag_test_ratio > 1.0 for t, e, h in rows if t > 1.05)
    assert ekf.stats["mag_rejected"] > 0


def test_no_imu_samples_make_the_attitude_invalid():
    def no_imu(t, meas):
        if t >= 1.0:
            meas[M.M_N_IMU] = 0
        return meas

    ekf = Ekf()
    rows = _resting(3.0, ekf, tamper=no_imu)
    assert all(h.attitude_valid for t, e, h in rows if t < 1.9)
    h = rows[-1][2]
    assert not h.attitude_valid and not h.xy_valid and not h.z_valid and h.since_imu > 1.0


def test_the_health_snapshot_is_frozen_and_the_truth_always_valid():
    truth = TruthEstimator()
    assert truth.health() is TRUTH and TRUTH.xy_valid and TRUTH.global_valid and TRUTH.eph == 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        TRUTH.xy_valid = False  # type: ignore[misc]
    ekf = Ekf()
    rows = _resting(1.0, ekf)
    h = rows[-1][2]
    assert h.position_valid and h.problems() == [] and 0.0 < h.eph < 0.5


def test_ekf2_parameters_have_px4_names_and_defaults():
    table = {p.name: p for p in param_table(EkfConfig)}
    c = EkfConfig()
    expect = {"EKF2_GPS_P_GATE": 5.0, "EKF2_GPS_V_GATE": 5.0, "EKF2_BARO_GATE": 5.0, "EKF2_MAG_GATE": 3.0,
              "EKF2_NOAID_TOUT": 5e6, "EKF2_REQ_EPH": 3.0, "EKF2_REQ_EPV": 5.0, "EKF2_REQ_NSATS": 6.0,
              "EKF2_REQ_SACC": 0.5, "EKF2_GPS_CTRL": 7.0, "EKF2_BARO_CTRL": 1.0}
    assert set(table) == set(expect)
    for name, value in expect.items():
        assert getattr(c, table[name].field) == value, name
    assert table["EKF2_NOAID_TOUT"].unit == "us" and c.noaid_timeout_s == 5.0
    with pytest.raises(ValueError, match="EkfConfig.noaid_tout"):
        EkfConfig(noaid_tout=0.0)
