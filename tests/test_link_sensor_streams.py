"""link.streams.sensors: HIGHRES_IMU, SCALED_IMU, SCALED_PRESSURE, GPS_RAW_INT from the receiver, SYS_STATUS
sensor health, ESTIMATOR_STATUS and WIND_COV, and GLOBAL_POSITION_INT / ATTITUDE from the estimate."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from link_harness import LinkRig
from pymavlink.dialects.v20 import common as M

from controller.model import measurements as Ms
from controller.model.enums import Mode
from controller.transport import wire
from controller.model.home import DEFAULT_HOME
from link.geodesy import Home
from sitl.physics.plant import Plant
from sitl.physics.world import World
from sitl.sensors.suite import SensorConfig
from controller.model.vehicle import VehicleModel

SENSORS = M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL | M.MAV_SYS_STATUS_SENSOR_3D_MAG \
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | M.MAV_SYS_STATUS_SENSOR_GPS


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    r = LinkRig(tmp_path_factory.mktemp("sensor-streams"), stub=True)
    yield r
    r.close()


def _sensed(config=SensorConfig(), seconds=1.0, x0=None):
    """A hovering world after ``seconds``: its state message with the latest samples."""
    model = VehicleModel()
    if x0 is None:
        x0 = np.zeros(16)
        x0[0:3] = (10.0, -20.0, -30.0)
        x0[12] = model.hover_thrust
    w = World(Plant(model, ground=None, x0=x0), sensors=config, seed=3)
    for _ in range(int(seconds / 0.002)):
        w.step(model.hover_thrust, np.zeros(3), 2)
    return w.encode_state(500, w.t, w.x, False, w.t_after(2))


def _feed(rig, payload, until, timeout=4.0, estimate=None):
    """Publish ``payload`` (and ``estimate``) until a message satisfies ``until``; returns it."""
    deadline = time.monotonic() + timeout
    rig.gcs.drain()
    while time.monotonic() < deadline:
        rig.stub.sim_session.put(rig.stub.keys.telemetry, payload)  # the simulator's key: its role
        if estimate is not None:
            rig.stub.session.put(rig.stub.keys.estimate, estimate.encode())
        rig.stub.status(500, 1.0, Mode.MISSION, True)
        for m in rig.gcs.drain():
            if until(m):
                return m
        time.sleep(0.05)
    raise AssertionError("not seen")


def test_sensor_messages_are_the_simulated_samples(rig):
    payload = _sensed()
    msg = wire.SensedStateMsg.decode(payload)
    m = msg.meas
    last = Ms.M_IMU + (int(m[Ms.M_N_IMU]) - 1) * Ms.IMU_STRIDE
    hi = _feed(rig, payload, lambda x: x.get_type() == "HIGHRES_IMU")
    assert (hi.xacc, hi.yacc, hi.zacc) == pytest.approx(tuple(m[last + 4:last + 7]), abs=1e-5)
    assert (hi.xgyro, hi.ygyro, hi.zgyro) == pytest.approx(tuple(m[last + 1:last + 4]), abs=1e-6)
    assert (hi.xmag, hi.ymag, hi.zmag) == pytest.approx(tuple(m[Ms.M_MAG + 1:Ms.M_MAG + 4]), abs=1e-6)
    assert hi.abs_pressure == pytest.approx(m[Ms.M_BARO + 1] / 100.0, rel=1e-6)
    assert hi.pressure_alt == pytest.approx(488.0 + 30.0, abs=1.0)
    sc = rig.gcs.wait("SCALED_IMU", 3.0)
    assert sc.zacc == pytest.approx(m[last + 6] / 9.80665 * 1000.0, abs=1.0)  # mG
    assert sc.xmag == round(m[Ms.M_MAG + 1] * 1000.0)  # mgauss
    sp = rig.gcs.wait("SCALED_PRESSURE", 3.0)
    assert sp.press_abs == pytest.approx(m[Ms.M_BARO + 1] / 100.0, rel=1e-6)
    assert sp.temperature == round(m[Ms.M_BARO + 2] * 100.0)


def test_gps_raw_int_is_the_receivers_and_sys_status_says_which_sensors_work(rig):
    payload = _sensed()
    g = wire.SensedStateMsg.decode(payload).meas[Ms.M_GPS:Ms.M_GPS + Ms.GPS_SIZE]
    gps = _feed(rig, payload, lambda x: x.get_type() == "GPS_RAW_INT" and x.fix_type == 3)
    lat, lon, alt = Home(*DEFAULT_HOME).to_geodetic(*g[1:4])
    assert gps.lat == round(lat * 1e7) and gps.lon == round(lon * 1e7) and gps.alt == round(alt * 1000)
    assert (gps.satellites_visible, gps.eph, gps.epv, gps.h_acc, gps.v_acc) == (10, 70, 110, 900, 1780)
    assert gps.time_usec == round(g[0] * 1e6)  # the sample's time of validity
    st = rig.gcs.wait("SYS_STATUS", 3.0)
    assert st.onboard_control_sensors_present & SENSORS == SENSORS
    assert st.onboard_control_sensors_health & SENSORS == SENSORS
    # an outage: no fix, and the GPS unhealthy
    from sitl.sensors.gps import GpsParams

    out = _sensed(SensorConfig(gps=GpsParams(outages=((0.0, 10.0),))))
    gps = _feed(rig, out, lambda x: x.get_type() == "GPS_RAW_INT" and x.fix_type == M.GPS_FIX_TYPE_NO_FIX)
    assert gps.satellites_visible == 0
    st = _feed(rig, out, lambda x: x.get_type() == "SYS_STATUS"
               and not x.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_GPS)
    assert st.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    # a vehicle without a magnetometer says so
    nomag = _sensed(SensorConfig(mag=None))
    st = _feed(rig, nomag, lambda x: x.get_type() == "SYS_STATUS"
               and not x.onboard_control_sensors_present & M.MAV_SYS_STATUS_SENSOR_3D_MAG)
    assert st.onboard_control_sensors_present & M.MAV_SYS_STATUS_SENSOR_GPS


def _estimate(t, pos, yaw, since_gps=0.05, glitch=False):
    x = np.zeros(12)
    x[0:3] = pos
    x[6:9] = (0.0, 0.0, math.tan(yaw / 4.0))
    z = np.zeros(3)
    return wire.EstimatorStatusMsg(
        t, x, np.array([0.05, 0.06, 0.1]), np.full(3, 0.02), np.full(3, 0.01), z, z, 0.0, 0.2, 0.1, 0.05, 0.3,
        0.4, since_gps, 0.02, 0.01, np.array([3.0, -1.0, 0.0]), 0.25, 0.04, glitch)


def test_position_and_attitude_come_from_the_estimate_when_there_is_one(rig):
    payload = _sensed()  # the true vehicle is at (10, -20, -30), heading north
    est = _estimate(1.0, (11.0, -19.0, -31.0), 0.3)
    g = _feed(rig, payload, lambda x: x.get_type() == "GLOBAL_POSITION_INT" and x.relative_alt == 31000,
              estimate=est)
    lat, lon, _ = Home(*DEFAULT_HOME).to_geodetic(11.0, -19.0, -31.0)
    assert g.lat == round(lat * 1e7) and g.lon == round(lon * 1e7)
    att = rig.gcs.wait("ATTITUDE", 3.0)
    assert att.yaw == pytest.approx(0.3, abs=1e-6)
    es = _feed(rig, payload, lambda x: x.get_type() == "ESTIMATOR_STATUS", estimate=est)
    for flag in (M.ESTIMATOR_ATTITUDE, M.ESTIMATOR_VELOCITY_HORIZ, M.ESTIMATOR_VELOCITY_VERT,
                 M.ESTIMATOR_POS_HORIZ_ABS, M.ESTIMATOR_POS_VERT_ABS):
        assert es.flags & flag, flag
    assert not es.flags & (M.ESTIMATOR_CONST_POS_MODE | M.ESTIMATOR_GPS_GLITCH)
    assert (es.vel_ratio, es.pos_horiz_ratio, es.mag_ratio) == pytest.approx((0.2, 0.1, 0.4))
    assert es.pos_horiz_accuracy == pytest.approx(math.hypot(0.05, 0.06), rel=1e-5)
    wc = _feed(rig, payload, lambda x: x.get_type() == "WIND_COV", estimate=est)
    assert (wc.wind_x, wc.wind_y, wc.wind_z) == pytest.approx((3.0, -1.0, 0.0))
    assert wc.var_horiz == pytest.approx(0.25) and wc.horiz_accuracy == pytest.approx(0.04)
    # ten seconds without GPS and a glitch: dead reckoning
    lost = _estimate(1.1, (11.0, -19.0, -31.0), 0.3, since_gps=10.0, glitch=True)
    es = _feed(rig, payload, lambda x: x.get_type() == "ESTIMATOR_STATUS" and x.flags & M.ESTIMATOR_CONST_POS_MODE,
               estimate=lost)
    assert es.flags & M.ESTIMATOR_GPS_GLITCH and not es.flags & M.ESTIMATOR_POS_HORIZ_ABS


def test_estimate_messages_carry_the_estimate_s_own_time(rig):
    """The estimate comes at the status rate, the state every step: a fast lockstep can have the state 0.2 s
    of simulated time ahead. LOCAL_POSITION_NED, ATTITUDE and GLOBAL_POSITION_INT are stamped with the time
    of the estimate they carry (as PX4 stamps its messages with their sample's time), the IMU with the state's."""
    payload = _sensed()  # the state at t = 1.0 s
    est = _estimate(0.8, (11.0, -19.0, -31.0), 0.3)
    lp = _feed(rig, payload, lambda x: x.get_type() == "LOCAL_POSITION_NED" and x.z == pytest.approx(-31.0),
               estimate=est)
    assert lp.time_boot_ms == 800
    for name in ("ATTITUDE", "GLOBAL_POSITION_INT"):
        msg = _feed(rig, payload, lambda x: x.get_type() == name, estimate=est)
        assert msg.time_boot_ms == 800, name
    imu = _feed(rig, payload, lambda x: x.get_type() == "SCALED_IMU", estimate=est)
    assert imu.time_boot_ms == 1000


def test_estimator_status_msg_checks():
    est = _estimate(1.0, (0.0, 0.0, 0.0), 0.0)
    assert wire.EstimatorStatusMsg.decode(est.encode()).encode() == est.encode()
    bad = wire.EstimatorStatusMsg(**{**est.__dict__, "vel_ratio": math.nan})
    with pytest.raises(wire.WireError):
        wire.EstimatorStatusMsg.decode(bad.encode())
    bad = wire.EstimatorStatusMsg(**{**est.__dict__, "pos_sd": np.array([-1.0, 0.0, 0.0])})
    with pytest.raises(wire.WireError):
        wire.EstimatorStatusMsg.decode(bad.encode())
