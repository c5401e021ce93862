"""link.streams: telemetry streams, their content from the vehicle's state, rates, health."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from link_harness import LinkRig
from pymavlink.dialects.v20 import common as M

from controller.math import mrp
from controller.model.enums import Mode, StatusFlag
from link import modes
from controller.model.home import DEFAULT_HOME
from link.geodesy import Home


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    r = LinkRig(tmp_path_factory.mktemp("telemetry"), stub=True)
    yield r
    r.close()


def test_heartbeat_identifies_a_px4_quadrotor(rig):
    rig.stub.status(1, 1.0, Mode.ARMED, True)
    hb = rig.gcs.wait("HEARTBEAT", 3.0, lambda m: m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
    assert hb.type == M.MAV_TYPE_QUADROTOR and hb.autopilot == M.MAV_AUTOPILOT_PX4
    assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert hb.system_status == M.MAV_STATE_ACTIVE
    assert hb.get_srcComponent() == 1
    rig.gcs.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HEARTBEAT, 100000)
    seen = {}
    try:
        for mode in Mode:
            rig.stub.status(2 + mode, 2.0, mode, mode != Mode.DISARMED)
            time.sleep(0.15)
            rig.gcs.drain()
            hb = rig.gcs.wait("HEARTBEAT", 3.0)
            seen[mode] = (hb.custom_mode, bool(hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED))
    finally:
        rig.gcs.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HEARTBEAT, 0)
        rig.stub.status(20, 3.0, Mode.DISARMED, False)
    # one (custom mode, armed) per mode, but for PX4's Hold (on the ground, armed or not, and in the air) and
    # PX4's AUTO.LAND, which DESCEND shows as
    assert len(set(seen.values())) == len(Mode) - 2 and seen[Mode.ARMED] == seen[Mode.HOLD]
    assert seen[Mode.DESCEND] == seen[Mode.LAND]
    px4 = {mode: (custom >> 16 & 255, custom >> 24) for mode, (custom, _) in seen.items()}
    assert px4 == {Mode.DISARMED: (4, 3), Mode.ARMED: (4, 3), Mode.TAKEOFF: (4, 2), Mode.HOLD: (4, 3),
                   Mode.MISSION: (4, 4), Mode.RTL: (4, 5), Mode.LAND: (4, 6), Mode.TRACK: (4, 11),
                   Mode.POSITION: (3, 0), Mode.ORBIT: (3, 1), Mode.ALTITUDE: (2, 0), Mode.OFFBOARD: (6, 0),
                   Mode.DESCEND: (4, 6), Mode.FOLLOW: (4, 8)}


def test_base_mode_flags_as_px4_derives_them(rig):
    want = {Mode.MISSION: 29, Mode.POSITION: 81, Mode.ALTITUDE: 81, Mode.ORBIT: 17, Mode.OFFBOARD: 17}
    got = {}
    try:
        for i, mode in enumerate(want):
            rig.stub.status(30 + i, 4.0, mode, True)
            hb = rig.gcs.wait("HEARTBEAT", 3.0, lambda h, m=mode: h.custom_mode == modes.custom_mode(m))
            got[mode] = hb.base_mode & ~M.MAV_MODE_FLAG_SAFETY_ARMED
    finally:
        rig.stub.status(40, 5.0, Mode.DISARMED, False)
    assert got == want


def test_position_attitude_and_reference_follow_the_state(rig):
    sigma = mrp.from_quaternion(np.array([math.cos(0.25), 0.0, 0.0, math.sin(0.25)]))  # yaw 0.5 rad
    deadline = time.monotonic() + 3
    rig.gcs.drain()
    while time.monotonic() < deadline:
        rig.stub.state(100, 12.5, (10.0, -20.0, -30.0), (1.0, 2.0, -0.5), tuple(sigma), on_ground=False)
        rig.stub.status(100, 12.5, Mode.MISSION, True)
        time.sleep(0.05)
        if any(m.get_type() == "GLOBAL_POSITION_INT" and m.relative_alt == 30000 for m in rig.gcs.drain()):
            break
    g = rig.gcs.wait("GLOBAL_POSITION_INT", 2.0)
    lat, lon, alt = Home(*DEFAULT_HOME).to_geodetic(10.0, -20.0, -30.0)
    assert g.lat == round(lat * 1e7) and g.lon == round(lon * 1e7) and abs(g.alt - alt * 1000) <= 1
    assert g.relative_alt == 30000 and (g.vx, g.vy, g.vz) == (100, 200, -50)
    assert g.time_boot_ms == 12500  # simulated time
    assert g.hdg == pytest.approx(math.degrees(0.5) * 100, abs=2)
    lp = rig.gcs.wait("LOCAL_POSITION_NED", 2.0)
    assert (lp.x, lp.y, lp.z) == pytest.approx((10.0, -20.0, -30.0))
    att = rig.gcs.wait("ATTITUDE", 2.0)
    assert att.yaw == pytest.approx(0.5, abs=1e-6) and abs(att.roll) < 1e-6
    q = rig.gcs.wait("ATTITUDE_QUATERNION", 2.0)
    assert (q.q1, q.q4) == pytest.approx((math.cos(0.25), math.sin(0.25)), abs=1e-6)
    gps = rig.gcs.wait("GPS_RAW_INT", 2.0)
    assert gps.fix_type == M.GPS_FIX_TYPE_3D_FIX and gps.lat == g.lat
    hud = rig.gcs.wait("VFR_HUD", 2.0)
    assert hud.climb == pytest.approx(0.5) and hud.groundspeed == pytest.approx(math.hypot(1, 2), abs=1e-4)
    ext = rig.gcs.wait("EXTENDED_SYS_STATE", 2.0)
    assert ext.landed_state == M.MAV_LANDED_STATE_IN_AIR
    tgt = rig.gcs.wait("POSITION_TARGET_LOCAL_NED", 2.0)
    assert (tgt.x, tgt.y, tgt.z) == pytest.approx((1.0, 2.0, -3.0))
    eso = [m for m in rig.gcs.collect(0.5, "DEBUG_VECT")]
    names = {m.name: m for m in eso}
    assert set(names) == {"ESO_ACC", "ESO_ROT"}
    assert (names["ESO_ACC"].x, names["ESO_ACC"].z) == pytest.approx((0.1, 0.3))
    assert rig.gcs.wait("HOME_POSITION", 3.0) is not None  # streamed, not only on request


def test_sys_status_health_keeps_tools_quiet(rig):
    s = rig.gcs.wait("SYS_STATUS", 3.0)
    fence = M.MAV_SYS_STATUS_GEOFENCE
    assert s.onboard_control_sensors_present & fence and not s.onboard_control_sensors_enabled & fence  # none set
    assert s.onboard_control_sensors_health & fence
    assert s.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL


def _sys_status(rig, accept):
    rig.gcs.drain()
    return rig.gcs.wait("SYS_STATUS", 3.0, accept)


def test_fence_bits_follow_the_controller(rig):
    fence = M.MAV_SYS_STATUS_GEOFENCE
    try:
        rig.stub.status(50, 6.0, Mode.HOLD, True, flags=StatusFlag.FENCE_ENABLED)
        s = _sys_status(rig, lambda m: m.onboard_control_sensors_enabled & fence)
        assert s is not None and s.onboard_control_sensors_health & fence
        rig.stub.status(51, 6.1, Mode.RTL, True, flags=StatusFlag.FENCE_ENABLED | StatusFlag.FENCE_BREACHED)
        s = _sys_status(rig, lambda m: not m.onboard_control_sensors_health & fence)
        assert s is not None and s.onboard_control_sensors_enabled & fence
    finally:
        rig.stub.status(52, 6.2, Mode.DISARMED, False)


def test_battery_in_sys_status_and_battery_status(rig):
    rig.stub.battery(7.0, voltage_v=15.2, current_a=21.5, remaining=0.43)
    s = _sys_status(rig, lambda m: m.voltage_battery != 0xFFFF)
    assert (s.voltage_battery, s.current_battery, s.battery_remaining) == (15200, 2150, 43)
    assert s.onboard_control_sensors_present & M.MAV_SYS_STATUS_SENSOR_BATTERY
    b = rig.gcs.wait("BATTERY_STATUS", 3.0)
    assert b.voltages[:4] == [3800] * 4 and b.voltages[4] == 0xFFFF  # 4 cells, the pack's voltage shared
    assert (b.current_battery, b.current_consumed, b.battery_remaining) == (2150, 100, 43)
    rig.stub.status(53, 7.0, Mode.HOLD, True, flags=StatusFlag.BATTERY_LOW)
    b = rig.gcs.wait("BATTERY_STATUS", 3.0, lambda m: m.charge_state == M.MAV_BATTERY_CHARGE_STATE_LOW)
    assert b is not None
    rig.stub.status(54, 7.1, Mode.DISARMED, False)


def test_attitude_target_global_target_and_orbit_status(rig):
    sigma_d = np.array([0.0, 0.0, math.tan(0.3 / 4.0)])
    try:
        rig.stub.status(60, 8.0, Mode.ORBIT, True, target_ned=np.array([30.0, 0.0, -12.0]), orbit_radius=-15.0,
                        sigma_d=sigma_d, omega_d_body=np.array([0.0, 0.0, 0.2]), thrust_norm=0.55)
        o = rig.gcs.wait("ORBIT_EXECUTION_STATUS", 3.0)
        lat, lon, alt = Home(*DEFAULT_HOME).to_geodetic(30.0, 0.0, -12.0)
        assert o.radius == -15.0 and o.frame == M.MAV_FRAME_GLOBAL
        assert (o.x, o.y) == (round(lat * 1e7), round(lon * 1e7)) and o.z == pytest.approx(alt, abs=1e-3)
        a = rig.gcs.wait("ATTITUDE_TARGET", 3.0)
        assert a.q == pytest.approx([math.cos(0.15), 0.0, 0.0, math.sin(0.15)], abs=1e-6)
        assert a.body_yaw_rate == pytest.approx(0.2) and a.thrust == pytest.approx(0.55)
        g = rig.gcs.wait("POSITION_TARGET_GLOBAL_INT", 3.0)
        lat, lon, alt = Home(*DEFAULT_HOME).to_geodetic(1.0, 2.0, -3.0)  # the stub's reference
        assert (g.lat_int, g.lon_int) == (round(lat * 1e7), round(lon * 1e7)) and g.alt == pytest.approx(alt)
    finally:
        rig.stub.status(61, 8.1, Mode.HOLD, True)
    rig.gcs.drain()
    assert not rig.gcs.collect(1.2, "ORBIT_EXECUTION_STATUS")  # only while orbiting
    rig.stub.status(62, 8.2, Mode.DISARMED, False)


def test_losing_the_controller_is_reported_within_a_second(rig):
    rig.gcs.drain()
    t0 = time.monotonic()
    rig.stub.dead("controller")
    try:
        txt = rig.gcs.wait("STATUSTEXT", 2.0, lambda m: "controller lost" in m.text)
        assert txt is not None and txt.severity == M.MAV_SEVERITY_CRITICAL
        hb = rig.gcs.wait("HEARTBEAT", 2.0)
        assert hb.system_status == M.MAV_STATE_CRITICAL
        assert time.monotonic() - t0 < 1.0 + 1.0  # STATUSTEXT at once; heartbeat at its 1 Hz
        st = rig.gcs.wait("SYS_STATUS", 2.0)
        assert not st.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    finally:
        rig.stub.alive("controller")
    assert rig.gcs.wait("STATUSTEXT", 2.0, lambda m: "controller connected" in m.text) is not None
    assert rig.gcs.wait("HEARTBEAT", 3.0, lambda m: m.system_status != M.MAV_STATE_CRITICAL) is not None


def test_events_become_statustext_long_ones_chunked(rig):
    rig.gcs.drain()
    rig.stub.event("x" * 120, 3)
    parts = [m for m in rig.gcs.collect(1.0, "STATUSTEXT") if m.text.startswith("x")]
    assert len(parts) == 3 and {m.id for m in parts} != {0} and [m.chunk_seq for m in parts] == [0, 1, 2]
    assert "".join(m.text for m in parts) == "x" * 120 and parts[0].severity == 3


def test_a_text_of_whole_chunks_ends_with_an_empty_one_and_the_ground_station_joins_them(rig):
    rig.gcs.drain()
    mark = rig.gcs.seen.texts_heard
    rig.stub.event("y" * 100, 4)
    parts = [m for m in rig.gcs.collect(1.0, "STATUSTEXT") if m.text.startswith("y") or m.chunk_seq == 2]
    assert [(m.chunk_seq, len(m.text)) for m in parts] == [(0, 50), (1, 50), (2, 0)]  # the NUL chunk ends it
    assert rig.gcs.wait_text("yyy", 0.5, since=mark) == "y" * 100


def test_request_data_stream_sets_group_rates(rig):
    gcs = rig.gcs
    rig.stub.state(200, 20.0, on_ground=True)  # a state to stream ATTITUDE from (whatever ran before)
    gcs.mav.request_data_stream_send(1, 1, M.MAV_DATA_STREAM_EXTRA1, 25, 1)
    time.sleep(0.3)
    gcs.drain()
    t0 = time.monotonic()
    n = len(gcs.collect(1.0, "ATTITUDE"))
    rate = n / (time.monotonic() - t0)
    assert 15 <= rate <= 35  # 25 Hz requested (default 10)
    gcs.mav.request_data_stream_send(1, 1, M.MAV_DATA_STREAM_EXTRA1, 0, 0)
    time.sleep(0.3)
    gcs.drain()
    assert len(gcs.collect(0.7, "ATTITUDE")) == 0
    gcs.mav.request_data_stream_send(1, 1, M.MAV_DATA_STREAM_EXTRA1, 10, 1)
