"""Unmodified MAVSDK-Python scripts written for PX4 SITL fly this vehicle.

Each test is a script as a PX4 user writes it (takeoff and hold, go-to,
orbit, return, a mission with return after it, manual control), run against
its own real-time stack; what the vehicle did is checked on the simulator's
true state.
"""

from __future__ import annotations

import asyncio
import math

import numpy as np
import pytest
from mavsdk_harness import first, fly_script, geodetic, horizontal, send_sticks, take_off, truth_samples, truth_until, yaw_deg

from mavsdk.action import OrbitYawBehavior
from mavsdk.mission import MissionItem, MissionPlan
from mavsdk.mission_raw import MissionItem as RawItem
from mavsdk.telemetry import FlightMode, LandedState

pytestmark = pytest.mark.slow


async def _landed_disarmed(v, drone, timeout: float = 120.0):
    await first(drone.telemetry.landed_state(), lambda s: s == LandedState.ON_GROUND, timeout)
    await first(drone.telemetry.armed(), lambda a: not a, 30)  # COM_DISARM_LAND: 2 s
    return await truth_until(v, lambda s: s.on_ground or s.altitude_m < 0.05, 5)


def test_takeoff_to_the_altitude_set_hold_land_and_disarm():
    async def script(v, drone):
        await drone.action.set_takeoff_altitude(4.0)
        assert await drone.action.get_takeoff_altitude() == pytest.approx(4.0)
        assert await drone.param.get_param_float("MIS_TAKEOFF_ALT") == pytest.approx(4.0)  # the PX4 parameter
        await take_off(v, drone, 4.0)
        await drone.action.hold()
        held = await truth_samples(v, 3.0)
        start = held[0].pos_ned
        assert max(np.linalg.norm(s.pos_ned - start) for s in held) < 0.3
        assert all(abs(s.altitude_m - 4.0) < 0.3 for s in held)
        await drone.action.land()
        await first(drone.telemetry.flight_mode(), lambda m: m == FlightMode.LAND, 10)
        await first(drone.telemetry.landed_state(), lambda s: s == LandedState.ON_GROUND, 60)
        await drone.action.disarm()  # before COM_DISARM_LAND would
        await first(drone.telemetry.armed(), lambda a: not a, 10)
        s = v.state
        assert s.altitude_m < 0.05 and horizontal(s, *start[:2]) < 0.5

    fly_script(script)


def test_goto_location_arrives_and_holds_orbit_circles_facing_the_centre_and_return_lands_at_home():
    radius, speed = 5.0, 2.5  # m, m/s

    async def script(v, drone):
        await drone.action.set_return_to_launch_altitude(10.0)
        await take_off(v, drone, 5.0)
        lat, lon, alt = geodetic(v, 50.0, 0.0, 5.0)
        await drone.action.goto_location(lat, lon, alt, 0.0)  # absolute altitude, as MAVSDK sends it
        await truth_until(v, lambda s: horizontal(s, 50.0, 0.0) < 1.0 and abs(s.altitude_m - 5.0) < 1.0
                          and np.linalg.norm(s.vel_ned) < 0.3, 60)
        held = await truth_samples(v, 3.0)
        assert max(horizontal(s, 50.0, 0.0) for s in held) < 1.0
        assert max(abs(s.altitude_m - 5.0) for s in held) < 1.0

        clat, clon, _ = geodetic(v, 50.0, radius, 5.0)  # the vehicle is on the circle already
        await drone.action.do_orbit(radius, speed, OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER, clat, clon, alt)
        await first(drone.telemetry.flight_mode(), lambda m: m == FlightMode.POSCTL, 10)  # PX4: POSCTL.ORBIT
        await asyncio.sleep(5.0)  # on the circle and up to speed
        lap = await truth_samples(v, 2 * math.pi * radius / speed)
        r = np.array([horizontal(s, 50.0, radius) for s in lap])
        assert np.all(np.abs(r - radius) < 1.0), (r.min(), r.max())
        facing = []
        for s in lap:
            bearing = math.degrees(math.atan2(radius - s.pos_ned[1], 50.0 - s.pos_ned[0]))
            facing.append(abs((yaw_deg(s) - bearing + 180.0) % 360.0 - 180.0))
        assert max(facing) < 10.0, max(facing)
        v_h = np.array([math.hypot(*s.vel_ned[:2]) for s in lap])
        assert abs(np.mean(v_h) - speed) < 0.1 * speed and np.all(np.abs(v_h - speed) < 0.1 * speed), v_h
        assert abs(np.mean([s.altitude_m for s in lap]) - 5.0) < 0.5

        await drone.action.return_to_launch()
        await first(drone.telemetry.flight_mode(), lambda m: m == FlightMode.RETURN_TO_LAUNCH, 10)
        s = await _landed_disarmed(v, drone)
        assert horizontal(s, 0.0, 0.0) < 1.0

    fly_script(script, timeout=300)


def test_return_lands_at_a_rally_point_closer_than_home():
    async def script(v, drone):
        lat, lon, _ = geodetic(v, 45.0, 10.0, 0.0)
        rally = RawItem(0, 6, 5100, 0, 1, 0, 0, 0, 0, int(lat * 1e7), int(lon * 1e7), 8.0, 2)  # GLOBAL_RELATIVE_ALT_INT
        await drone.mission_raw.upload_rally_points([rally])
        await drone.action.set_return_to_launch_altitude(10.0)
        await take_off(v, drone, 5.0)
        glat, glon, galt = geodetic(v, 40.0, 0.0, 5.0)
        await drone.action.goto_location(glat, glon, galt, 0.0)
        await truth_until(v, lambda s: horizontal(s, 40.0, 0.0) < 1.0, 60)
        await drone.action.return_to_launch()
        s = await _landed_disarmed(v, drone)
        assert horizontal(s, 45.0, 10.0) < 1.0, s.pos_ned

    fly_script(script, timeout=300)


def _item(v, north: float, east: float, up: float) -> MissionItem:
    lat, lon, _ = geodetic(v, north, east, up)
    nan = float("nan")
    return MissionItem(lat, lon, up, 3.0, True, nan, nan, MissionItem.CameraAction.NONE, nan, nan, 1.0, nan, nan,
                       MissionItem.VehicleAction.NONE)


def test_a_mission_with_return_after_it_ends_landed_at_home():
    async def script(v, drone):
        plan = MissionPlan([_item(v, 15.0, 0.0, 5.0), _item(v, 15.0, 15.0, 6.0), _item(v, 0.0, 15.0, 5.0)])
        await drone.mission.set_return_to_launch_after_mission(True)
        await drone.action.set_return_to_launch_altitude(8.0)
        await drone.mission.upload_mission(plan)
        await drone.action.arm()
        await drone.mission.start_mission()
        await first(drone.mission.mission_progress(), lambda p: p.current == p.total and p.total == 3, 120)
        s = await _landed_disarmed(v, drone, 180)
        assert horizontal(s, 0.0, 0.0) < 1.0, s.pos_ned
        assert await drone.mission.is_mission_finished()

    fly_script(script, timeout=300)


def test_manual_control_in_position_mode_moves_and_then_holds():
    async def script(v, drone):
        # The sticks come from this test's event loop through gRPC at 20 Hz of wall time: on a starved
        # CI machine a gap can pass PX4's 0.5 s COM_RC_LOSS_T (that failsafe is checked in lockstep in
        # test_modes_manual.py), so this flight allows 3 s. Each stick phase lasts its seconds of simulated time.
        await drone.param.set_param_float("COM_RC_LOSS_T", 3.0)
        await take_off(v, drone, 5.0)
        start = v.state.pos_ned
        await send_sticks(v, drone, 0.0, 0.0, 0.5, 0.0, 0.5)  # centred (MAVSDK's throttle 0.5 is centre)
        await drone.manual_control.start_position_control()
        await first(drone.telemetry.flight_mode(), lambda m: m == FlightMode.POSCTL, 10)
        await send_sticks(v, drone, 0.6, 0.0, 0.5, 0.0, 3.0)  # pitch forward: north at yaw 0
        moved = v.state
        assert moved.pos_ned[0] - start[0] > 2.0 and abs(moved.altitude_m - 5.0) < 0.5, \
            (moved.pos_ned - start, moved.altitude_m, v.status.mode, [e.text for e in v.events][-5:])
        released = moved.t
        centred = asyncio.ensure_future(send_sticks(v, drone, 0.0, 0.0, 0.5, 0.0, 10.0))  # released: brakes and holds
        rest = await truth_until(v, lambda s: np.linalg.norm(s.vel_ned) < 0.2, 60)
        assert rest.t - released < 5.0, rest.t - released  # from ~5.5 m/s at MPC_ACC_HOR 3 m/s^2, jerk-limited
        held = await truth_samples(v, 2.5)
        await centred
        assert max(np.linalg.norm(s.pos_ned - held[0].pos_ned) for s in held) < 0.3
        assert all(np.linalg.norm(s.vel_ned) < 0.3 for s in held), [round(float(np.linalg.norm(s.vel_ned)), 2) for s in held]
        await drone.action.land()
        await _landed_disarmed(v, drone)

    fly_script(script)
