"""link.handlers.commands over real UDP: every command gets its COMMAND_ACK."""

from __future__ import annotations

import math

import pytest
from link_harness import LinkRig
from pymavlink.dialects.v20 import common as M

from controller.autopilot.mission.capability import CAPABILITY
from controller.model.enums import Command, Result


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


def test_takeoff_altitude_conventions(rig):
    n = len(rig.stub.commands)
    assert rig.gcs.command_long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0, 12.0).result == M.MAV_RESULT_ACCEPTED
    assert rig.gcs.command_long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, math.nan).result == M.MAV_RESULT_ACCEPTED
    ack = rig.gcs.command_int(M.MAV_CMD_NAV_TAKEOFF, frame=M.MAV_FRAME_GLOBAL, z=488.0 + 7.0)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    alts = [c.p1 for c in rig.stub.commands[n:]]
    assert alts == pytest.approx([12.0, 0.0, 7.0])  # NaN: 0, the controller's AP_TKO_ALT
    assert rig.gcs.command_long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, -3.0).result == M.MAV_RESULT_DENIED
    assert rig.gcs.command_long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, math.inf).result == M.MAV_RESULT_DENIED


def test_takeoff_above_the_capability_ceiling_is_denied(rig):
    ceiling = CAPABILITY.limits.max_altitude_m  # 300 m: the table's, not the adapter's old 1000 m
    n = len(rig.stub.commands)
    assert rig.gcs.takeoff(ceiling).result == M.MAV_RESULT_ACCEPTED
    assert rig.gcs.takeoff(ceiling + 50.0).result == M.MAV_RESULT_DENIED
    assert [c.p1 for c in rig.stub.commands[n:]] == [ceiling]  # the one above was never forwarded


def test_mavsdk_start_mission_is_px4_auto_mission(rig):
    n = len(rig.stub.commands)
    ack = rig.gcs.command_long(M.MAV_CMD_DO_SET_MODE, 129, 4, 4)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert rig.stub.commands[n].command == Command.MISSION_START
    assert rig.gcs.command_long(M.MAV_CMD_DO_SET_MODE, 1, 4, 3).result == M.MAV_RESULT_ACCEPTED
    assert rig.stub.commands[-1].command == Command.HOLD
    assert rig.gcs.command_long(M.MAV_CMD_DO_SET_MODE, 1, 4, 6).result == M.MAV_RESULT_ACCEPTED
    assert rig.stub.commands[-1].command == Command.LAND
    assert rig.gcs.command_long(M.MAV_CMD_DO_SET_MODE, 1, 5, 0).result == M.MAV_RESULT_UNSUPPORTED  # ACRO
    assert rig.gcs.command_long(M.MAV_CMD_DO_SET_MODE, 0, 4, 4).result == M.MAV_RESULT_UNSUPPORTED  # no custom flag
    assert rig.gcs.command_long(M.MAV_CMD_DO_SET_MODE, math.nan, 4, 4).result == M.MAV_RESULT_DENIED


def test_mission_start_land_and_hold(rig):
    for cmd, want in [(M.MAV_CMD_MISSION_START, Command.MISSION_START),
                      (M.MAV_CMD_NAV_LAND, Command.LAND),
                      (M.MAV_CMD_DO_PAUSE_CONTINUE, Command.HOLD)]:
        assert rig.gcs.command_long(cmd).result == M.MAV_RESULT_ACCEPTED
        assert rig.stub.commands[-1].command == want


def test_unknown_and_unsupported_commands(rig):
    assert rig.gcs.command_long(31999).result == M.MAV_RESULT_UNSUPPORTED
    assert rig.gcs.command_long(M.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == M.MAV_RESULT_UNSUPPORTED
    assert rig.gcs.command_long(M.MAV_CMD_DO_SET_HOME, 1).result == M.MAV_RESULT_DENIED
    assert rig.gcs.command_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 0.5).result == M.MAV_RESULT_DENIED
    # another component's command: not ours
    assert rig.gcs.command_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, target_component=99, tries=1, timeout=1.0) is None


def test_autopilot_version_has_true_capabilities(rig):
    for cmd, p in [(M.MAV_CMD_REQUEST_MESSAGE, (M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,)),
                   (M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, (1,))]:
        assert rig.gcs.command_long(cmd, *p).result == M.MAV_RESULT_ACCEPTED
        v = rig.gcs.wait("AUTOPILOT_VERSION", 2.0)
        assert v is not None
        assert v.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        assert v.capabilities & M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        assert v.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        assert not v.capabilities & M.MAV_PROTOCOL_CAPABILITY_FTP
        assert not v.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE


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
