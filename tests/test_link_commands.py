"""link.handlers.commands over real UDP: every command gets its COMMAND_ACK."""

from __future__ import annotations

import math

import pytest
from link_harness import LinkRig
from pymavlink.dialects.v20 import common as M

from controller.autopilot.mission.capability import CAPABILITY
from controller.model.enums import Command, Mode, Result
from link import modes


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    r = LinkRig(tmp_path_factory.mktemp("commands"), stub=True)
    yield r
    r.close()


def test_arm_disarm_forwarded_with_force_and_broadcast_target(rig):
    n = len(rig.stub.commands)
    ack = rig.gcs.arm()
    assert ack.result == M.MAV_RESULT_ACCEPTED and ack.target_system == 255 and ack.target_component == 190
    ack = rig.gcs.disarm(force=True, target_component=0)  # param2 21196, to every component (as MAVProxy)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    got = rig.stub.commands[n:]
    assert [(c.command, c.force) for c in got] == [(Command.ARM, False), (Command.DISARM, True)]


def test_controller_refusal_becomes_denied(rig):
    rig.stub.command_result = Result.DENIED
    try:
        assert rig.gcs.command_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_DENIED
    finally:
        rig.stub.command_result = Result.ACCEPTED


HOME_ALT = 488.0  # the harness's home (DEFAULT_HOME)
NAN = math.nan


def last_text(rig) -> str:
    rig.gcs.drain()
    return "".join(list(rig.gcs.seen.statustext)[-4:])  # a long text comes in 50-byte chunks


def test_takeoff_param7_is_amsl_as_px4_reads_it(rig):
    n = len(rig.stub.commands)
    long = lambda z: rig.gcs.command_long(M.MAV_CMD_NAV_TAKEOFF, -1, 0, 0, NAN, NAN, NAN, z)  # noqa: E731
    assert long(HOME_ALT + 12.0).result == M.MAV_RESULT_ACCEPTED  # QGroundControl: current AMSL + height
    assert long(NAN).result == M.MAV_RESULT_ACCEPTED  # MAVSDK: all NaN -> MIS_TAKEOFF_ALT
    ack = rig.gcs.command_int(M.MAV_CMD_NAV_TAKEOFF, frame=M.MAV_FRAME_GLOBAL, z=HOME_ALT + 7.0)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    # PX4 ignores COMMAND_INT's frame: z is AMSL in a RELATIVE_ALT frame too.
    ack = rig.gcs.command_int(M.MAV_CMD_NAV_TAKEOFF, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, z=HOME_ALT + 9.0)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    alts = [c.p1 for c in rig.stub.commands[n:]]
    assert alts[0] == pytest.approx(12.0) and math.isnan(alts[1]) and alts[2:] == pytest.approx([7.0, 9.0])
    # 12 m AMSL is below a 488 m home: refused, with the reason, and not forwarded; in either message.
    assert long(12.0).result == M.MAV_RESULT_DENIED
    assert "AMSL" in last_text(rig)
    ack = rig.gcs.command_int(M.MAV_CMD_NAV_TAKEOFF, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, z=9.0)
    assert ack.result == M.MAV_RESULT_DENIED and "AMSL" in last_text(rig)
    assert long(math.inf).result == M.MAV_RESULT_DENIED
    assert len(rig.stub.commands) == n + 4


def test_takeoff_above_the_capability_ceiling_is_denied(rig):
    ceiling = CAPABILITY.limits.max_altitude_m  # 300 m: the table's, not the adapter's old 1000 m
    n = len(rig.stub.commands)
    assert rig.gcs.takeoff(ceiling).result == M.MAV_RESULT_ACCEPTED  # GroundStation adds home's altitude
    assert rig.gcs.takeoff(ceiling + 50.0).result == M.MAV_RESULT_DENIED
    assert [c.p1 for c in rig.stub.commands[n:]] == pytest.approx([ceiling])  # the one above was never forwarded


MODE_TABLE = [  # (main, sub) -> the controller mode asked for (PX4's DO_SET_MODE table)
    ((4, 4), Mode.MISSION), ((4, 0), Mode.MISSION), ((4, 3), Mode.HOLD), ((4, 6), Mode.LAND), ((4, 5), Mode.RTL),
    ((4, 2), Mode.TAKEOFF), ((3, 0), Mode.POSITION), ((3, 1), Mode.POSITION), ((2, 0), Mode.ALTITUDE),
    ((6, 0), Mode.OFFBOARD),
]


@pytest.mark.parametrize("px4,mode", MODE_TABLE)
def test_do_set_mode_table(rig, px4, mode):
    n = len(rig.stub.commands)
    ack = rig.gcs.command_long(M.MAV_CMD_DO_SET_MODE, 129, *px4)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    got = rig.stub.commands[n:]
    # every mode change goes to the controller's commander, Hold while in Hold included (one place decides)
    assert [(c.command, c.p1) for c in got] == [(Command.SET_MODE, float(mode))]


def test_set_mode_message_has_the_same_table_and_one_ack_for_qgcs_three(rig):
    for (main, sub), mode in MODE_TABLE:
        n = len(rig.stub.commands)
        rig.gcs.drain()
        for _ in range(3):  # QGroundControl sends it up to three times
            rig.gcs.set_mode_message(main, sub)
        ack = rig.gcs.wait("COMMAND_ACK", 2.0, lambda a: a.command == M.MAV_CMD_DO_SET_MODE)
        assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED  # acked as PX4 acks it: DO_SET_MODE
        rig.gcs.collect(0.3)
        got = [(c.command, c.p1) for c in rig.stub.commands[n:]]
        assert 1 <= len(got) <= 3 and set(got) == {(Command.SET_MODE, float(mode))}


def test_set_mode_refusals(rig):
    n = len(rig.stub.commands)
    assert rig.gcs.command_long(M.MAV_CMD_DO_SET_MODE, 1, 5, 0).result == M.MAV_RESULT_UNSUPPORTED  # ACRO
    assert rig.gcs.command_long(M.MAV_CMD_DO_SET_MODE, 1, 7, 0).result == M.MAV_RESULT_UNSUPPORTED  # STABILIZED
    assert rig.gcs.command_long(M.MAV_CMD_DO_SET_MODE, 0, 4, 4).result == M.MAV_RESULT_UNSUPPORTED  # no custom flag
    assert rig.gcs.command_long(M.MAV_CMD_DO_SET_MODE, NAN, 4, 4).result == M.MAV_RESULT_DENIED
    # Disarmed on the ground the vehicle is in Hold, as PX4: Hold is where it is; READY is no PX4 state.
    assert rig.gcs.wait("HEARTBEAT", 3.0, lambda h: h.custom_mode == 3 << 24 | 4 << 16) is not None
    assert rig.gcs.command_long(M.MAV_CMD_DO_SET_MODE, 1, 4, 1).result == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert "READY" in last_text(rig)
    rig.stub.status(1, 1.0, Mode.HOLD, True)
    assert rig.gcs.wait("HEARTBEAT", 3.0, lambda h: h.custom_mode == 3 << 24 | 4 << 16
                        and h.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED) is not None
    assert rig.gcs.command_long(M.MAV_CMD_DO_SET_MODE, 1, 4, 1).result == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert rig.gcs.command_long(M.MAV_CMD_DO_SET_MODE, 1, 4, 11).result == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert len(rig.stub.commands) == n
    rig.stub.status(2, 2.0, Mode.DISARMED, False)
    assert rig.gcs.wait("HEARTBEAT", 3.0, lambda h: h.custom_mode == 3 << 24 | 4 << 16
                        and not h.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED) is not None
    rig.stub.command_result = Result.DENIED  # the controller: not now
    try:
        assert rig.gcs.command_long(M.MAV_CMD_DO_SET_MODE, 1, 4, 5).result == M.MAV_RESULT_TEMPORARILY_REJECTED
        assert rig.gcs.command_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_DENIED
    finally:
        rig.stub.command_result = Result.ACCEPTED


def test_return_to_launch_and_guided_enable(rig):
    assert rig.gcs.return_to_launch().result == M.MAV_RESULT_ACCEPTED
    assert rig.stub.commands[-1].command == Command.RETURN
    assert rig.gcs.command_long(M.MAV_CMD_NAV_GUIDED_ENABLE, 1).result == M.MAV_RESULT_ACCEPTED
    c = rig.stub.commands[-1]
    assert (c.command, c.p1) == (Command.SET_MODE, float(Mode.OFFBOARD))
    n = len(rig.stub.commands)
    assert rig.gcs.command_long(M.MAV_CMD_NAV_GUIDED_ENABLE, 0).result == M.MAV_RESULT_ACCEPTED  # not in offboard
    assert rig.gcs.command_long(M.MAV_CMD_NAV_GUIDED_ENABLE, NAN).result == M.MAV_RESULT_DENIED
    assert len(rig.stub.commands) == n


def _north_of_home(metres: float) -> tuple[float, float]:
    from link.geodesy import DEFAULT_HOME, Home

    return Home(*DEFAULT_HOME).to_geodetic(metres, 0.0, 0.0)[:2]


def test_reposition_forms_qgc_and_mavsdk_send(rig):
    gcs = rig.gcs
    n = len(rig.stub.commands)
    # QGC pause: COMMAND_LONG, everything NaN.
    assert gcs.command_long(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, NAN, NAN, NAN).result == 0
    # QGC go to: COMMAND_INT in MAV_FRAME_GLOBAL at the current AMSL altitude.
    lat, lon = _north_of_home(100.0)
    assert gcs.command_int(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, frame=M.MAV_FRAME_GLOBAL,
                           x=round(lat * 1e7), y=round(lon * 1e7), z=HOME_ALT + 10.0).result == 0
    # QGC change altitude: only param7.
    assert gcs.command_long(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, NAN, NAN, HOME_ALT + 20.0).result == 0
    # MAVSDK goto_location: GLOBAL_INT, param4 yaw in radians, speed unset.
    assert gcs.command_int(M.MAV_CMD_DO_REPOSITION, NAN, 1, NAN, 1.5, frame=M.MAV_FRAME_GLOBAL_INT,
                           x=round(lat * 1e7), y=round(lon * 1e7), z=HOME_ALT + 5.0).result == 0
    # INT32_MAX: latitude / longitude not given; z AMSL whatever the frame (PX4 ignores it).
    assert gcs.command_int(M.MAV_CMD_DO_REPOSITION, 3.0, 1, 0, NAN, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                           x=2**31 - 1, y=2**31 - 1, z=HOME_ALT + 15.0).result == 0
    got = rig.stub.commands[n:]
    assert all(c.command == Command.REPOSITION and c.p6 == 1.0 for c in got)
    pause, goto, alt, mavsdk, rel = got
    assert all(math.isnan(v) for v in (pause.p1, pause.p2, pause.p3, pause.p4, pause.p5))
    assert (goto.p3, goto.p4, goto.p5) == pytest.approx((100.0, 0.0, -10.0), abs=0.01)
    assert math.isnan(alt.p3) and math.isnan(alt.p4) and alt.p5 == pytest.approx(-20.0)
    assert mavsdk.p2 == pytest.approx(1.5) and mavsdk.p5 == pytest.approx(-5.0, abs=0.01)
    assert rel.p1 == 3.0 and math.isnan(rel.p3) and rel.p5 == pytest.approx(-15.0)


def test_bad_reposition_and_orbit_fields_are_refused_with_a_reason(rig):
    gcs = rig.gcs
    n = len(rig.stub.commands)
    bad = [
        lambda: gcs.command_long(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, 95.0, 8.0, HOME_ALT),  # latitude
        lambda: gcs.command_long(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, NAN, NAN, math.inf),
        lambda: gcs.command_long(M.MAV_CMD_DO_REPOSITION, math.inf, 1, 0, NAN, NAN, NAN, NAN),
        lambda: gcs.command_long(M.MAV_CMD_DO_REPOSITION, 500.0, 1, 0, NAN, NAN, NAN, NAN),  # 500 m/s
        lambda: gcs.command_long(M.MAV_CMD_DO_ORBIT, 10, -2.0, 0, 0, NAN, NAN, NAN),  # negative speed
        lambda: gcs.command_long(M.MAV_CMD_DO_ORBIT, math.inf, 2.0, 0, 0, NAN, NAN, NAN),
        lambda: gcs.command_int(M.MAV_CMD_DO_ORBIT, 10, 2, 0, 0, frame=M.MAV_FRAME_GLOBAL_INT,
                                x=int(91e7), y=0, z=HOME_ALT),
    ]
    for send in bad:
        before = len(gcs.seen.statustext)
        assert send().result == M.MAV_RESULT_DENIED
        gcs.collect(0.1)
        assert len(gcs.seen.statustext) > before
    ack = gcs.command_int(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, frame=M.MAV_FRAME_LOCAL_NED, x=0, y=0, z=-5.0)
    assert ack.result == 9  # MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME
    # MAVProxy's `guided LAT LON 20` (RELATIVE_ALT frame, 20 typed): PX4 flies to 20 m AMSL, into the ground
    # under a 488 m home; refused here, saying that z is AMSL.
    lat, lon = _north_of_home(20.0)
    for cmd in (M.MAV_CMD_DO_REPOSITION, M.MAV_CMD_DO_ORBIT):
        ack = gcs.command_int(cmd, -1 if cmd == M.MAV_CMD_DO_REPOSITION else 5, 1, 0, 0,
                              frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT, x=round(lat * 1e7), y=round(lon * 1e7), z=20.0)
        assert ack.result == M.MAV_RESULT_DENIED
        assert "is AMSL whatever COMMAND_INT's frame says" in last_text(rig)
    assert len(rig.stub.commands) == n  # none reached the controller


def test_orbit_as_qgc_and_mavsdk_send_it(rig):
    gcs = rig.gcs
    n = len(rig.stub.commands)
    lat, lon = _north_of_home(30.0)
    # QGC: COMMAND_INT, signed radius, yaw behaviour 5 (unchanged), centre, AMSL altitude.
    assert gcs.command_int(M.MAV_CMD_DO_ORBIT, -15.0, NAN, 5, NAN, frame=M.MAV_FRAME_GLOBAL,
                           x=round(lat * 1e7), y=round(lon * 1e7), z=HOME_ALT + 12.0).result == 0
    # MAVSDK do_orbit: COMMAND_INT in MAV_FRAME_GLOBAL_RELATIVE_ALT with an AMSL z (PX4 ignores the frame).
    assert gcs.command_int(M.MAV_CMD_DO_ORBIT, 8.0, 2.0, 0, NAN, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                           x=round(lat * 1e7), y=round(lon * 1e7), z=HOME_ALT + 6.0).result == 0
    # Centre and altitude NaN: around where the vehicle is.
    assert gcs.command_long(M.MAV_CMD_DO_ORBIT, 5.0, 1.0, 0, NAN, NAN, NAN, NAN).result == 0
    qgc, mavsdk, here = rig.stub.commands[n:]
    assert all(c.command == Command.ORBIT for c in (qgc, mavsdk, here))
    assert (qgc.p1, qgc.p3) == (-15.0, 5.0) and math.isnan(qgc.p2)
    assert (qgc.p4, qgc.p5, qgc.p6) == pytest.approx((30.0, 0.0, -12.0), abs=0.01)
    assert (mavsdk.p1, mavsdk.p2) == (8.0, 2.0) and mavsdk.p6 == pytest.approx(-6.0, abs=0.01)
    assert all(math.isnan(v) for v in (here.p4, here.p5, here.p6))


def test_mission_start_land_and_hold(rig):
    for cmd, want in [(M.MAV_CMD_MISSION_START, Command.MISSION_START),
                      (M.MAV_CMD_NAV_LAND, Command.LAND),
                      (M.MAV_CMD_DO_PAUSE_CONTINUE, Command.REPOSITION)]:  # a pause: a reposition with no point
        assert rig.gcs.command_long(cmd).result == M.MAV_RESULT_ACCEPTED
        assert rig.stub.commands[-1].command == want


def test_unknown_and_unsupported_commands(rig):
    assert rig.gcs.command_long(31999).result == M.MAV_RESULT_UNSUPPORTED
    assert rig.gcs.command_long(M.MAV_CMD_DO_FLIGHTTERMINATION, 1).result == M.MAV_RESULT_UNSUPPORTED
    assert rig.gcs.command_long(M.MAV_CMD_DO_SET_HOME, 1).result == M.MAV_RESULT_DENIED
    assert rig.gcs.command_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 0.5).result == M.MAV_RESULT_DENIED
    # another component's command: not ours
    assert rig.gcs.command_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, target_component=99, tries=1, timeout=1.0) is None


def test_autopilot_version_has_true_capabilities_and_px4s_release(rig):
    for cmd, p in [(M.MAV_CMD_REQUEST_MESSAGE, (M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,)),
                   (M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, (1,))]:
        assert rig.gcs.command_long(cmd, *p).result == M.MAV_RESULT_ACCEPTED
        v = rig.gcs.wait("AUTOPILOT_VERSION", 2.0)
        assert v is not None
        for bit in ("MISSION_INT", "COMMAND_INT", "MAVLINK2", "MISSION_FENCE", "MISSION_RALLY",
                    "SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "SET_ATTITUDE_TARGET"):
            assert v.capabilities & getattr(M, "MAV_PROTOCOL_CAPABILITY_" + bit), bit
        for bit in ("FTP", "TERRAIN", "FLIGHT_TERMINATION", "COMPASS_CALIBRATION"):
            assert not v.capabilities & getattr(M, "MAV_PROTOCOL_CAPABILITY_" + bit), bit
        major, minor, patch, kind = (v.flight_sw_version >> 24, v.flight_sw_version >> 16 & 255,
                                     v.flight_sw_version >> 8 & 255, v.flight_sw_version & 255)
        assert (major, minor, kind) == (1, 15, 255) and patch >= 0  # QGC accepts PX4 >= 1.4.1; an official release
        assert v.middleware_sw_version == v.os_sw_version != v.flight_sw_version  # this project's own version


def test_protocol_version_is_answered_with_mavlink2(rig):
    from link.dialect import decode_protocol_version

    pv = rig.gcs.protocol_version()  # REQUEST_MESSAGE 300, as QGroundControl asks
    assert pv is not None and (pv.version, pv.min_version, pv.max_version) == (200, 100, 200)
    rig.gcs.drain()
    assert rig.gcs.command_long(M.MAV_CMD_REQUEST_PROTOCOL_VERSION, 1).result == M.MAV_RESULT_ACCEPTED
    frame = rig.gcs.wait("UNKNOWN_300", 2.0)
    assert frame is not None and decode_protocol_version(frame.data).version == 200


def test_request_message_and_home(rig):
    assert rig.gcs.command_long(M.MAV_CMD_GET_HOME_POSITION).result == M.MAV_RESULT_ACCEPTED
    h = rig.gcs.wait("HOME_POSITION", 2.0)
    assert h.latitude == 473977420 and h.longitude == 85455940 and h.altitude == 488000
    assert rig.gcs.command_long(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN).result == 0
    assert rig.gcs.wait("GPS_GLOBAL_ORIGIN", 2.0).latitude == 473977420
    assert rig.gcs.command_long(M.MAV_CMD_REQUEST_MESSAGE, 60000).result == M.MAV_RESULT_UNSUPPORTED
    assert rig.gcs.command_long(M.MAV_CMD_REQUEST_MESSAGE, math.nan).result == M.MAV_RESULT_DENIED


def test_message_interval_set_get_and_disable(rig):
    gcs = rig.gcs
    assert rig.gcs.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_VFR_HUD, 50000).result == 0
    assert rig.gcs.command_long(M.MAV_CMD_GET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_VFR_HUD).result == 0
    assert gcs.wait("MESSAGE_INTERVAL", 2.0).interval_us == 50000
    assert rig.gcs.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HEARTBEAT, -1).result == 0
    gcs.drain()
    assert gcs.wait("HEARTBEAT", 1.6) is None
    assert rig.gcs.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HEARTBEAT, 0).result == 0
    assert gcs.wait("HEARTBEAT", 2.0) is not None
    assert rig.gcs.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, 60000, 1000).result == M.MAV_RESULT_UNSUPPORTED
    assert rig.gcs.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, math.nan).result == M.MAV_RESULT_DENIED


def test_retransmitted_command_is_acked_once(rig):
    rig.gcs.drain()
    n = len(rig.stub.commands)
    for conf in range(3):
        rig.gcs.mav.command_long_send(1, 1, M.MAV_CMD_NAV_LAND, conf, 0, 0, 0, 0, 0, 0, 0)
    acks = []
    while (m := rig.gcs.wait("COMMAND_ACK", 1.0)) is not None:
        acks.append(m)
    # Sent back to back, the repeats arrive while the first is in flight or after it: never more acks
    # than commands, and each forwarded command is acked.
    assert 1 <= len(acks) <= 3 and len(rig.stub.commands) - n == len(acks)
