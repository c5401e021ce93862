"""link.handlers.setpoints: offboard setpoints, sticks, the target to follow and GCS heartbeats, as PX4 reads them.

The conversions are checked on the functions (every frame, every type-mask
family, the refusals); the stream over real UDP and zenoh against the adapter
with a stub vehicle subscribed to ``Keys.setpoint``.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from link_harness import LinkRig
from pymavlink.dialects.v20 import common as M

from controller.math import mrp
from controller.transport import wire
from controller.model.home import DEFAULT_HOME
from link.geodesy import Home
from link.handlers.setpoints import (SetpointRefused, attitude_setpoint, follow_target, global_setpoint,
                                     local_setpoint, manual_control)

NAN = math.nan
IGNORE_POS = 0b111
IGNORE_VEL = 0b111 << 3
IGNORE_ACC = 0b111 << 6
IGNORE_YAW = M.POSITION_TARGET_TYPEMASK_YAW_IGNORE
IGNORE_YAW_RATE = M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
HOME = Home(*DEFAULT_HOME)


def local(frame=M.MAV_FRAME_LOCAL_NED, mask=0, pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0), acc=(0.0, 0.0, 0.0),
          yaw=0.0, yaw_rate=0.0):
    return M.MAVLink_set_position_target_local_ned_message(0, 1, 1, frame, mask, *pos, *vel, *acc, yaw, yaw_rate)


def state(pos=(1.0, 2.0, -3.0), yaw=0.0):
    x = np.zeros(16)
    x[0:3] = pos
    x[6:9] = (0.0, 0.0, math.tan(yaw / 4.0))  # a pure yaw as an MRP
    return x


# ----------------------------------------------------------------------------- local NED
def test_type_mask_families_px4_accepts():
    position = local(mask=IGNORE_VEL | IGNORE_ACC | IGNORE_YAW_RATE, pos=(5.0, 0.0, -5.0), yaw=1.0)
    sp = local_setpoint(position, None)
    assert sp.pos_ned == (5.0, 0.0, -5.0) and all(math.isnan(v) for v in sp.vel_ned + sp.acc_ned)
    assert sp.yaw == 1.0 and math.isnan(sp.yaw_rate)
    velocity = local(mask=IGNORE_POS | IGNORE_ACC | IGNORE_YAW, vel=(1.0, -1.0, 0.5), yaw_rate=0.2)
    sp = local_setpoint(velocity, None)
    assert sp.vel_ned == (1.0, -1.0, 0.5) and math.isnan(sp.yaw) and sp.yaw_rate == 0.2
    accel = local(mask=IGNORE_POS | IGNORE_VEL | IGNORE_YAW | IGNORE_YAW_RATE, acc=(0.5, 0.0, -0.1))
    assert local_setpoint(accel, None).acc_ned == (0.5, 0.0, -0.1)
    feed_forward = local(mask=IGNORE_YAW_RATE, pos=(1.0, 2.0, -3.0), vel=(0.1, 0.2, 0.0), acc=(0.0, 0.0, 0.0))
    sp = local_setpoint(feed_forward, None)
    assert sp.pos_ned == (1.0, 2.0, -3.0) and sp.vel_ned == (0.1, 0.2, 0.0) and sp.acc_ned == (0.0, 0.0, 0.0)
    mixed = local(mask=M.POSITION_TARGET_TYPEMASK_Z_IGNORE | IGNORE_ACC | 0b11 << 3 | IGNORE_YAW,
                  pos=(3.0, 4.0, 0.0), vel=(0.0, 0.0, -1.0))  # horizontal position, vertical velocity
    sp = local_setpoint(mixed, None)
    assert sp.pos_ned[:2] == (3.0, 4.0) and math.isnan(sp.pos_ned[2]) and sp.vel_ned[2] == -1.0


def test_body_and_offset_frames():
    x = state(pos=(10.0, 20.0, -5.0), yaw=math.pi / 2)  # facing east
    body_vel = local(M.MAV_FRAME_BODY_NED, IGNORE_POS | IGNORE_ACC | IGNORE_YAW, vel=(2.0, 0.0, 0.0))
    sp = local_setpoint(body_vel, x)
    assert sp.vel_ned == pytest.approx((0.0, 2.0, 0.0), abs=1e-9)  # forward is east
    offset = local(M.MAV_FRAME_LOCAL_OFFSET_NED, IGNORE_VEL | IGNORE_ACC | IGNORE_YAW, pos=(1.0, 0.0, -1.0))
    assert local_setpoint(offset, x).pos_ned == pytest.approx((11.0, 20.0, -6.0))
    body_offset = local(M.MAV_FRAME_BODY_OFFSET_NED, IGNORE_VEL | IGNORE_ACC | IGNORE_YAW, pos=(3.0, 1.0, 0.0))
    assert local_setpoint(body_offset, x).pos_ned == pytest.approx((9.0, 23.0, -5.0), abs=1e-9)  # 3 fwd, 1 right
    with pytest.raises(SetpointRefused, match="needs the vehicle's state"):
        local_setpoint(offset, None)


@pytest.mark.parametrize("msg,why", [
    (local(M.MAV_FRAME_LOCAL_ENU), "coordinate frame"),
    (local(M.MAV_FRAME_GLOBAL), "coordinate frame"),
    (local(mask=IGNORE_POS | IGNORE_VEL | IGNORE_ACC), "invalid"),  # yaw alone: PX4 refuses it
    (local(mask=IGNORE_POS | IGNORE_VEL | M.POSITION_TARGET_TYPEMASK_FORCE_SET), "force"),
    (local(mask=IGNORE_VEL | IGNORE_ACC, pos=(NAN, 0.0, -5.0)), "not ignored"),
    (local(mask=IGNORE_POS | IGNORE_ACC, vel=(math.inf, 0.0, 0.0)), "not ignored"),
    (local(mask=IGNORE_VEL | IGNORE_ACC, yaw=NAN), "yaw"),
    (local(mask=M.POSITION_TARGET_TYPEMASK_Y_IGNORE | IGNORE_VEL | IGNORE_ACC), "together"),
    (local(mask=M.POSITION_TARGET_TYPEMASK_Z_IGNORE | IGNORE_VEL | IGNORE_ACC), "down axis"),
])
def test_masks_and_values_refused(msg, why):
    with pytest.raises(SetpointRefused, match=why):
        local_setpoint(msg, state())


# ----------------------------------------------------------------------------- global
@pytest.mark.parametrize("frame,alt,down", [
    (M.MAV_FRAME_GLOBAL_INT, DEFAULT_HOME[2] + 10.0, -10.0),
    (M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 12.0, -12.0),
    (M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, 7.0, -7.0),  # the ground is flat at home's altitude
])
def test_global_int_altitude_frames(frame, alt, down):
    lat, lon, _ = HOME.to_geodetic(50.0, -20.0, 0.0)
    m = M.MAVLink_set_position_target_global_int_message(0, 1, 1, frame, IGNORE_VEL | IGNORE_ACC | IGNORE_YAW,
                                                         round(lat * 1e7), round(lon * 1e7), alt,
                                                         0, 0, 0, 0, 0, 0, 0, 0)
    sp = global_setpoint(m, HOME)
    assert sp.pos_ned == pytest.approx((50.0, -20.0, down), abs=0.02)


def test_global_refusals():
    base = dict(time_boot_ms=0, target_system=1, target_component=1, type_mask=IGNORE_VEL | IGNORE_ACC,
                lat_int=473977420, lon_int=85455940, alt=500.0, vx=0, vy=0, vz=0, afx=0, afy=0, afz=0, yaw=0,
                yaw_rate=0)
    for frame in (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_LOCAL_NED):  # PX4: _INT only
        with pytest.raises(SetpointRefused, match="coordinate frame"):
            global_setpoint(M.MAVLink_set_position_target_global_int_message(coordinate_frame=frame, **base), HOME)
    bad = dict(base, lat_int=int(95e7))
    with pytest.raises(SetpointRefused, match="out of range"):
        global_setpoint(M.MAVLink_set_position_target_global_int_message(
            coordinate_frame=M.MAV_FRAME_GLOBAL_INT, **bad), HOME)


# ----------------------------------------------------------------------------- attitude, sticks
def att(mask=0, q=(1.0, 0.0, 0.0, 0.0), rates=(0.0, 0.0, 0.0), thrust=0.5):
    return M.MAVLink_set_attitude_target_message(0, 1, 1, mask, q, *rates, thrust)


def test_attitude_target_forms():
    q = mrp.to_quaternion(np.array([0.0, 0.0, math.tan(0.5 / 4.0)]))  # 0.5 rad of yaw
    sp = attitude_setpoint(att(mask=0b111, q=list(q), thrust=0.6))
    assert sp.sigma == pytest.approx((0.0, 0.0, math.tan(0.5 / 4.0))) and sp.thrust == 0.6
    assert all(math.isnan(v) for v in sp.rates_body)
    sp = attitude_setpoint(att(mask=M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE, rates=(0.1, -0.2, 0.3)))
    assert all(math.isnan(v) for v in sp.sigma) and sp.rates_body == (0.1, -0.2, 0.3)
    with pytest.raises(SetpointRefused, match="thrust_body"):  # this dialect has no thrust_body: not zero thrust
        attitude_setpoint(att(mask=0b111 | 32))  # THRUST_BODY_SET
    for bad, why in [(att(mask=0b11 | M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE), "neither"),
                     (att(mask=0b111 | M.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE), "throttle"),
                     (att(q=(0.1, 0.0, 0.0, 0.0)), "unit"),
                     (att(q=(NAN, 0.0, 0.0, 1.0)), "unit"),
                     (att(thrust=1.5), "outside"),
                     (att(mask=M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE, rates=(NAN, 0.0, 0.0)), "roll")]:
        with pytest.raises(SetpointRefused, match=why):
            attitude_setpoint(bad)


def test_manual_control_scaling_as_qgc_and_mavsdk_send_it():
    sp = manual_control(M.MAVLink_manual_control_message(1, 1000, -500, 500, 250, 0))
    assert (sp.x, sp.y, sp.z, sp.r) == (1.0, -0.5, 0.0, 0.25)  # throttle 500 is centred
    sp = manual_control(M.MAVLink_manual_control_message(1, 0, 0, 1000, 0, 0))
    assert sp.z == 1.0
    sp = manual_control(M.MAVLink_manual_control_message(1, 32767, 32767, 32767, 32767, 0))
    assert (sp.x, sp.y, sp.z, sp.r) == (0.0, 0.0, 0.0, 0.0)  # INT16_MAX: axis not given, centred
    sp = manual_control(M.MAVLink_manual_control_message(1, -32000, 2000, 0, 0, 0))
    assert (sp.x, sp.y, sp.z) == (-1.0, 1.0, -1.0)


# ----------------------------------------------------------------------------- over the wire
@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    r = LinkRig(tmp_path_factory.mktemp("setpoints"), stub=True)
    yield r
    r.close()


def _published(rig, n: int, kind, timeout: float = 2.0) -> list:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = [m for m in rig.stub.setpoints[n:] if isinstance(m, kind)]
        if got:
            return got
        time.sleep(0.02)
    return []


# ----------------------------------------------------------------------------- FOLLOW_TARGET
def target(n=30.0, e=-20.0, up=2.0, vel=(1.0, -2.0, 0.5), lat=None, lon=None, alt=None):
    """A FOLLOW_TARGET as MAVSDK's follow_me sends it: NaN in every field PX4 does not read."""
    la, lo, al = HOME.to_geodetic(n, e, -up)
    la, lo, al = la if lat is None else lat, lo if lon is None else lon, al if alt is None else alt
    return M.MAVLink_follow_target_message(0, 1, round(la * 1e7), round(lo * 1e7), al, list(vel), [NAN] * 3,
                                           [1.0, NAN, NAN, NAN], [NAN] * 3, [NAN] * 3, 0)


def test_follow_target_becomes_the_target_in_ned_about_home():
    msg = follow_target(target(), HOME)
    assert np.allclose(msg.pos_ned, (30.0, -20.0, -2.0), atol=0.02)  # 1e-7 deg is about a centimetre
    assert msg.vel_ned == pytest.approx((1.0, -2.0, 0.5))
    standing = follow_target(target(vel=(0.0, 0.0, 0.0), alt=0.0), HOME)  # MAVSDK's example: AMSL 0, velocity unknown
    assert standing.vel_ned == (0.0, 0.0, 0.0) and standing.pos_ned[2] == pytest.approx(HOME.alt, abs=0.1)


@pytest.mark.parametrize("msg, why", [
    (target(lat=91.0), "latitude"),
    (target(lon=-181.0), "longitude"),
    (target(alt=NAN), "altitude"),
    (target(alt=math.inf), "altitude"),
    (target(alt=HOME.alt + 20000.0), "altitude"),
    (target(vel=(NAN, 0.0, 0.0)), "velocity"),
    (target(vel=(0.0, math.inf, 0.0)), "velocity"),
    (target(vel=(0.0, 0.0, 1e9)), "velocity"),
])
def test_follow_target_refusals(msg, why):
    with pytest.raises(SetpointRefused, match=why):
        follow_target(msg, HOME)


def test_follow_targets_reach_the_controller_and_bad_ones_are_said_once_a_second(rig):
    gcs = rig.gcs
    n = len(rig.stub.setpoints)
    gcs.mav.send(target())
    got = _published(rig, n, wire.FollowTargetMsg)
    assert got and np.allclose(got[0].pos_ned, (30.0, -20.0, -2.0), atol=0.02)
    n = len(rig.stub.setpoints)
    gcs.drain()
    for _ in range(100):
        gcs.mav.send(target(vel=(NAN, 0.0, 0.0)))
        gcs.mav.send(target(lat=95.0))
    texts = [m.text for m in gcs.collect(0.8, "STATUSTEXT") if m.text.startswith("FOLLOW_TARGET")]
    assert 1 <= len([t for t in texts if "velocity" in t]) <= 2 and 1 <= len([t for t in texts if "latitude" in t]) <= 2
    assert not [m for m in rig.stub.setpoints[n:] if isinstance(m, wire.FollowTargetMsg)]  # nothing followed


def test_setpoints_reach_the_controller_and_bad_ones_do_not(rig):
    gcs = rig.gcs
    n = len(rig.stub.setpoints)
    gcs.mav.send(local(mask=IGNORE_VEL | IGNORE_ACC | IGNORE_YAW_RATE, pos=(5.0, 0.0, -5.0)))
    got = _published(rig, n, wire.OffboardSetpointMsg)
    assert got and got[0].pos_ned == (5.0, 0.0, -5.0)
    n = len(rig.stub.setpoints)
    gcs.drain()
    for bad in (local(M.MAV_FRAME_LOCAL_ENU), local(mask=IGNORE_VEL | IGNORE_ACC, pos=(NAN, 0, 0)),
                att(mask=0b11 | M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE)):
        gcs.mav.send(bad)
    texts = [m.text for m in gcs.collect(1.0, "STATUSTEXT")]
    assert any("coordinate frame" in t for t in texts) and any("not ignored" in t for t in texts)
    assert not [m for m in rig.stub.setpoints[n:] if not isinstance(m, wire.GroundLinkMsg)]  # nothing flown


def test_a_flood_of_bad_setpoints_says_so_once_a_second(rig):
    gcs = rig.gcs
    gcs.drain()
    for _ in range(200):
        gcs.mav.send(local(M.MAV_FRAME_LOCAL_ENU))
    texts = [m.text for m in gcs.collect(0.8, "STATUSTEXT") if "coordinate frame" in m.text]
    assert 1 <= len(texts) <= 2


def test_attitude_sticks_and_heartbeat_are_published(rig):
    gcs = rig.gcs
    n = len(rig.stub.setpoints)
    gcs.mav.send(att(mask=0b111, thrust=0.4))
    assert _published(rig, n, wire.AttitudeSetpointMsg)[0].thrust == pytest.approx(0.4)
    gcs.mav.send(M.MAVLink_manual_control_message(1, 0, 1000, 750, 0, 0))
    sticks = _published(rig, n, wire.ManualControlMsg)[0]
    assert (sticks.y, sticks.z) == (1.0, 0.5)
    gcs.mav.send(M.MAVLink_manual_control_message(7, 0, 1000, 750, 0, 0))  # another vehicle's
    gcs.heartbeat()
    assert _published(rig, n, wire.GroundLinkMsg)[0].sysid == 255
    assert len([m for m in rig.stub.setpoints[n:] if isinstance(m, wire.ManualControlMsg)]) == 1
