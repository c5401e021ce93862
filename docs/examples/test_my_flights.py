import pytest
from sitl.api import landed, spiral_mission


@pytest.mark.vtol(mission=spiral_mission())  # the paper's spiral, eq. (58): 35 items about the default home
def test_paper_spiral_lands_within_5_cm(vtol_vehicle):
    v = vtol_vehicle
    v.upload_mission()  # MISSION_COUNT .. MISSION_ACK over MAVLink, the clock standing still
    v.start_mission()  # arm, MAV_CMD_MISSION_START
    v.run_until(landed, sim_timeout=300)  # simulated seconds; raises naming `landed` if it never holds
    fig = v.figures()  # every figure from the full-rate record
    assert fig.landed and fig.items_reached == 35
    assert max(fig.rms_m) < 0.05  # RMS tracking error north, east, down (m)


@pytest.mark.parametrize("vtol_vehicle", [{"controller": "se3"}, {"controller": "wang_su_repaired"}],
                         indirect=True)
def test_takeoff_then_hold_at_5_m(vtol_vehicle):
    v = vtol_vehicle
    v.gcs.arm(check=True)  # link.gcs.GroundStation: pymavlink, every command until its COMMAND_ACK
    v.gcs.takeoff(5.0, check=True)
    v.run_for(15.0)
    assert abs(v.state.altitude_m - 5.0) < 0.05 and v.status.armed
