"""The vehicle's flight settings, with PX4's parameter names, units and defaults (all REAL32 over MAVLink).

The vehicle follows the PX4 release it reports (:data:`controller.model.identity.PX4_VERSION`): where PX4 has the
same setting, the parameter has PX4's name, unit, default and meaning, so a
ground station or a MAVSDK script written for PX4 sets it the same way
(``set_takeoff_altitude`` writes ``MIS_TAKEOFF_ALT``, ``set_maximum_speed``
``MPC_XY_CRUISE``, ``set_return_to_launch_altitude`` ``RTL_RETURN_ALT``).
One name per setting. Departures, one line each, are said at the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller.model.enums import Mode
from controller.params import param

__all__ = ["FlightSettings", "YawMode", "FAILSAFE_ACTIONS", "failsafe_mode"]


class YawMode:
    """``MPC_YAW_MODE``: where the vehicle faces in autonomous flight when an item gives no heading."""

    TOWARDS_WAYPOINT = 0  # along the path (a smooth path: towards the waypoint ahead)
    TOWARDS_HOME = 1
    AWAY_FROM_HOME = 2
    ALONG_TRAJECTORY = 3


#: What each of PX4's failsafe action parameters asks for, by its value (PX4 numbers each one its own way);
#: a value not listed flies no mode (off, or a warning only). GF_ACTION 4 (terminate) lands in the air:
#: departure, the fence should not cost the vehicle (controller.autopilot.failsafe says where it disarms).
FAILSAFE_ACTIONS: dict[str, dict[int, Mode]] = {
    "NAV_RCL_ACT": {1: Mode.HOLD, 2: Mode.RTL, 3: Mode.LAND},
    "NAV_DLL_ACT": {1: Mode.HOLD, 2: Mode.RTL, 3: Mode.LAND},
    "COM_OBL_RC_ACT": {0: Mode.POSITION, 3: Mode.RTL, 4: Mode.LAND, 5: Mode.HOLD},
    "GF_ACTION": {2: Mode.HOLD, 3: Mode.RTL, 4: Mode.LAND, 5: Mode.LAND},
}


def failsafe_mode(parameter: str, value: float) -> Mode | None:
    """The mode PX4's failsafe ``parameter`` (``NAV_RCL_ACT``, ...) set to ``value`` flies, None for none."""
    return FAILSAFE_ACTIONS[parameter].get(int(value))


@dataclass(frozen=True)
class FlightSettings:
    """Vehicle settings the ground station sees as parameters (module docstring)."""

    # ---- takeoff, landing ------------------------------------------------------------------
    takeoff_alt: float = param(2.5, "MIS_TAKEOFF_ALT", 0.5, 300.0, "m", "takeoff altitude above home when none is given")
    climb_speed: float = param(1.5, "MPC_TKO_SPEED", 0.5, 5.0, "m/s", "peak vertical speed of a takeoff")
    land_speed: float = param(0.7, "MPC_LAND_SPEED", 0.2, 2.0, "m/s", "descent speed when landing")
    # PX4's land detector trigger time: on the ground this long is a touchdown
    touchdown_s: float = param(1.0, "LNDMC_TRIG_TIME", 0.1, 5.0, "s", "on the ground this long: touchdown")
    # PX4: a fraction of the range MPC_THR_MIN .. hover; this vehicle has no minimum throttle, so of the hover thrust
    low_thrust: float = param(0.3, "LNDMC_LOW_T_THR", 0.1, 0.9, "", "below this x hover thrust a climb's contact counts")
    disarm_delay: float = param(2.0, "COM_DISARM_LAND", -1.0, 600.0, "s", "disarm after a landing; <= 0 never")
    disarm_preflight: float = param(10.0, "COM_DISARM_PRFLT", -1.0, 600.0, "s",
                                   "disarm when armed this long without taking off; <= 0 never")
    # ---- autonomous flight -----------------------------------------------------------------
    cruise_speed: float = param(5.0, "MPC_XY_CRUISE", 0.5, 15.0, "m/s", "horizontal speed of missions, go-to, return")
    max_speed: float = param(12.0, "MPC_XY_VEL_MAX", 0.5, 15.0, "m/s", "no planned horizontal speed exceeds this")
    # departure: one bound for the whole planned acceleration (PX4 also has MPC_ACC_UP_MAX / _DOWN_MAX)
    acc_max: float = param(3.0, "MPC_ACC_HOR", 0.5, 6.0, "m/s^2", "peak planned acceleration")
    jerk_max: float = param(4.0, "MPC_JERK_AUTO", 1.0, 80.0, "m/s^3", "peak planned jerk of go-to and return legs")
    auto_up: float = param(3.0, "MPC_Z_V_AUTO_UP", 0.5, 8.0, "m/s", "climb speed of autonomous vertical legs (return)")
    auto_down: float = param(1.5, "MPC_Z_V_AUTO_DN", 0.5, 4.0, "m/s", "descent speed of autonomous vertical legs")
    yaw_rate_max_deg: float = param(45.0, "MPC_YAWRAUTO_MAX", 5.0, 180.0, "deg/s", "peak planned yaw rate")
    # PX4 multicopter defaults (rc.mc_defaults): a mission item is reached within these of where the plan reaches it
    accept_radius: float = param(2.0, "NAV_ACC_RAD", 0.05, 200.0, "m",
                                "an item is reached within this horizontal distance")
    accept_alt: float = param(0.8, "NAV_MC_ALT_RAD", 0.05, 200.0, "m", "and within this height")
    yaw_mode: float = param(0.0, "MPC_YAW_MODE", 0.0, 3.0, "",
                           "heading without an item yaw: 0 along the path, 1 towards home, 2 away from home, "
                           "3 along the trajectory", integer=True)
    # ---- return ---------------------------------------------------------------------------
    rtl_return_alt: float = param(60.0, "RTL_RETURN_ALT", 0.0, 300.0, "m", "return at least this high above home")
    rtl_descend_alt: float = param(30.0, "RTL_DESCEND_ALT", 2.0, 100.0, "m", "descend to this over home, then land")
    rtl_land_delay: float = param(0.0, "RTL_LAND_DELAY", -1.0, 300.0, "s",
                                 "wait at RTL_DESCEND_ALT before landing; -1 wait there for ever")
    # ---- failsafes (controller.autopilot.failsafe) ----------------------------------------
    gf_action: float = param(2.0, "GF_ACTION", 0.0, 5.0, "",
                            "on a geofence breach: 0 none, 1 warn, 2 hold, 3 return, 4 terminate (disarm on the ground "
                            "only), 5 land", integer=True)
    gf_max_hor: float = param(0.0, "GF_MAX_HOR_DIST", 0.0, 10000.0, "m", "farthest from home horizontally; 0 off")
    gf_max_ver: float = param(0.0, "GF_MAX_VER_DIST", 0.0, 10000.0, "m", "highest above home; 0 off")
    bat_low: float = param(0.15, "BAT_LOW_THR", 0.12, 0.5, "", "battery low: warn (fraction of the charge)")
    bat_crit: float = param(0.07, "BAT_CRIT_THR", 0.05, 0.5, "", "battery critical: COM_LOW_BAT_ACT")
    bat_emergency: float = param(0.05, "BAT_EMERGEN_THR", 0.03, 0.5, "", "battery emergency: COM_LOW_BAT_ACT")
    low_bat_action: float = param(0.0, "COM_LOW_BAT_ACT", 0.0, 3.0, "",
                                 "0 warn, 2 land at critical, 3 return at critical and land at emergency", integer=True)
    dl_loss_action: float = param(0.0, "NAV_DLL_ACT", 0.0, 3.0, "", "on data link loss: 0 off, 1 hold, 2 return, 3 land",
                                 integer=True)
    dl_loss_s: float = param(10.0, "COM_DL_LOSS_T", 5.0, 300.0, "s", "no ground-station heartbeat this long: link lost")
    # ---- the estimate (controller.autopilot.failsafe: PX4 commander's estimator checks) ------
    pos_fs_eph: float = param(5.0, "COM_POS_FS_EPH", -1.0, 400.0, "m",
                              "horizontal position error that invalidates the position (x 2.5 while valid); -1 off")
    vel_fs_evh: float = param(1.0, "COM_VEL_FS_EVH", 0.0, 400.0, "m/s", "horizontal velocity error that invalidates it")
    pos_fs_delay: float = param(1.0, "COM_POS_FS_DELAY", 1.0, 100.0, "s", "an estimate this old is not valid")
    posctl_navl: float = param(0.0, "COM_POSCTL_NAVL", 0.0, 1.0, "",
                              "position mode without a position: 0 altitude mode, 1 land (descend)", integer=True)
    # ---- offboard -------------------------------------------------------------------------
    offboard_loss_s: float = param(1.0, "COM_OF_LOSS_T", 0.1, 60.0, "s", "no offboard setpoint this long: offboard loss")
    offboard_loss_action: float = param(0.0, "COM_OBL_RC_ACT", 0.0, 5.0, "",
                                       "on offboard loss: 0 position (hold without sticks), 3 return, 4 land, 5 hold",
                                       integer=True)
    hover_thrust: float = param(0.5, "MPC_THR_HOVER", 0.1, 0.8, "", "normalised thrust that hovers (attitude setpoints)")
    # ---- follow target (FOLLOW_TARGET; PX4's follow_target_params.yaml) ------------------------
    # PX4 gives FLW_TGT_HT and FLW_TGT_DST no maximum; 100 m is where its stick adjustments stop
    follow_height: float = param(8.0, "FLW_TGT_HT", 8.0, 100.0, "m",
                                 "follow height: above home (FLW_TGT_ALT_M 0, 1) or above the target (2)")
    follow_distance: float = param(8.0, "FLW_TGT_DST", 1.0, 100.0, "m", "horizontal distance from the target")
    follow_angle: float = param(180.0, "FLW_TGT_FA", -180.0, 180.0, "deg",
                                "where round the target, from its course clockwise: 0 in front, 90 right, -90 left, "
                                "180 behind")
    follow_responsiveness: float = param(0.1, "FLW_TGT_RS", 0.0, 1.0, "",
                                         "target estimator: lower follows the target's moves sooner, higher filters "
                                         "more of its noise (taken within 0.1 .. 1, as PX4)")
    follow_alt_mode: float = param(0.0, "FLW_TGT_ALT_M", 0.0, 2.0, "",
                                   "0 constant height above home, 1 above the terrain (no distance sensor: as 0), "
                                   "2 above the target's altitude", integer=True)
    follow_max_vel: float = param(5.0, "FLW_TGT_MAX_VEL", 0.0, 20.0, "m/s",
                                  "fastest tangential speed round the target when the follow angle changes")
    # ---- position and altitude modes (MANUAL_CONTROL) ---------------------------------------
    manual_speed: float = param(10.0, "MPC_VEL_MANUAL", 0.5, 15.0, "m/s", "horizontal speed at full stick")
    manual_up: float = param(3.0, "MPC_Z_VEL_MAX_UP", 0.5, 8.0, "m/s", "climb speed at full stick")
    manual_down: float = param(1.5, "MPC_Z_VEL_MAX_DN", 0.5, 4.0, "m/s", "descent speed at full stick")
    manual_yaw_deg: float = param(150.0, "MPC_MAN_Y_MAX", 5.0, 400.0, "deg/s", "yaw rate at full stick")
    stick_deadzone: float = param(0.1, "MPC_HOLD_DZ", 0.0, 1.0, "", "centred sticks within this: hold")
    rc_override: float = param(1.0, "COM_RC_OVERRIDE", 0.0, 3.0, "",
                              "bit 0: sticks moved in an autonomous mode take over in position mode; bit 1: in "
                              "offboard too", integer=True)
    stick_override: float = param(30.0, "COM_RC_STICK_OV", 5.0, 80.0, "%", "stick deflection that takes over")
    manual_loss_s: float = param(0.5, "COM_RC_LOSS_T", 0.1, 35.0, "s", "no MANUAL_CONTROL this long: manual loss")
    # departure: PX4's default is 2 (Return); here 1 (Hold), what the ground-station users asked for
    manual_loss_action: float = param(1.0, "NAV_RCL_ACT", 1.0, 3.0, "", "on manual loss: 1 hold, 2 return, 3 land",
                                     integer=True)
    # ---- identity and logging ---------------------------------------------------------------
    mav_type: float = param(2.0, "MAV_TYPE", 2.0, 2.0, "", "MAVLink vehicle type: 2 quadrotor (the HEARTBEAT's type)",
                            integer=True)
    autostart: float = param(4001.0, "SYS_AUTOSTART", 4001.0, 4001.0, "",
                             "airframe: 4001, PX4's generic quadcopter (the x500 of its SITL)", integer=True)
    # read once, when the controller starts (PX4's logger reads it at boot); departure: 3 (AUX1 switch) acts as 0,
    # there is no RC switch here
    sdlog_mode: float = param(0.0, "SDLOG_MODE", -1.0, 4.0, "",
                              "when logs are written: -1 never, 0 from arming to disarming, 1 from boot to the first "
                              "disarm, 2 from boot to shutdown, 3 as 0, 4 from the first arming to shutdown",
                              integer=True)

    @property
    def yaw_rate_max(self) -> float:
        """``MPC_YAWRAUTO_MAX`` in rad/s (the planners' unit)."""
        return math.radians(self.yaw_rate_max_deg)

    @property
    def manual_yaw_rate(self) -> float:
        """``MPC_MAN_Y_MAX`` in rad/s."""
        return math.radians(self.manual_yaw_deg)
