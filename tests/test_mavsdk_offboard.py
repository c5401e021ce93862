"""MAVSDK-Python's offboard plugin, unmodified, flies this vehicle as it flies PX4.

Position steps, velocity in NED and body axes, attitude with thrust, a
streamed circle, and the offboard-loss failsafe when the script goes away;
checked on the simulator's true state.
"""

from __future__ import annotations

import asyncio
import math

import numpy as np
import pytest
from mavsdk_harness import first, fly_script, truth_samples, truth_until, yaw_deg

from controller.model.enums import Mode
from mavsdk.offboard import Attitude, PositionNedYaw, VelocityBodyYawspeed, VelocityNedYaw
from mavsdk.telemetry import FlightMode

pytestmark = pytest.mark.slow


def _near(target, tol):
    return lambda s: np.linalg.norm(s.pos_ned - np.asarray(target)) < tol and np.linalg.norm(s.vel_ned) < 0.2


def test_offboard_position_velocity_attitude_and_a_streamed_circle():
    async def script(v, drone):
        await drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -5.0, 0.0))  # a setpoint before start
        await drone.action.arm()
        await drone.offboard.start()  # from the ground, as PX4 allows
        await first(drone.telemetry.flight_mode(), lambda m: m == FlightMode.OFFBOARD, 10)
        for target in ((0.0, 0.0, -5.0), (5.0, 0.0, -5.0), (5.0, 10.0, -5.0)):  # hover 5 m; 5 m N; 10 m E
            await drone.offboard.set_position_ned(PositionNedYaw(*target, 0.0))
            await truth_until(v, _near(target, 0.3), 30)
            held = await truth_samples(v, 1.0)
            assert max(np.linalg.norm(s.pos_ned - np.asarray(target)) for s in held) < 0.3

        await drone.offboard.set_velocity_ned(VelocityNedYaw(1.0, 0.0, 0.0, 0.0))  # 1 m/s north
        await asyncio.sleep(2.0)
        seen = await truth_samples(v, 1.5)
        assert all(np.linalg.norm(s.vel_ned - (1.0, 0.0, 0.0)) < 0.2 for s in seen)
        await drone.offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 1.0, 0.0, 0.0))  # 1 m/s to the right
        await asyncio.sleep(2.0)
        seen = await truth_samples(v, 1.5)
        assert all(np.linalg.norm(s.vel_ned - (0.0, 1.0, 0.0)) < 0.2 for s in seen)  # yaw 0: right is east

        hover = await drone.param.get_param_float("MPC_THR_HOVER")
        await drone.offboard.set_attitude(Attitude(0.0, 0.0, 45.0, hover))  # level, yaw 45 deg, hover thrust
        await asyncio.sleep(2.5)
        seen = await truth_samples(v, 1.0)
        assert all(abs(yaw_deg(s) - 45.0) < 2.0 for s in seen), [yaw_deg(s) for s in seen]
        assert all(abs(s.vel_ned[2]) < 0.5 for s in seen)  # hover thrust: neither climbs nor falls fast

        centre, radius, speed = np.array([5.0, 5.0]), 5.0, 1.0  # m, m, m/s: from (5, 10) round (5, 5)
        await drone.offboard.set_position_ned(PositionNedYaw(5.0, 10.0, -5.0, 0.0))
        await truth_until(v, _near((5.0, 10.0, -5.0), 0.3), 30)
        w = speed / radius
        loop = asyncio.get_running_loop()
        t0, err, along = loop.time(), [], []
        while (t := loop.time() - t0) < 2 * math.pi / w:
            a = w * t
            p = centre + radius * np.array([math.sin(a), math.cos(a)])
            tangent = np.array([math.cos(a), -math.sin(a)])
            await drone.offboard.set_position_velocity_ned(PositionNedYaw(*p, -5.0, 0.0),
                                                           VelocityNedYaw(*(speed * tangent), 0.0, 0.0))
            if t > 3.0:  # on the circle a few seconds: where the vehicle is against the setpoint just sent
                d = v.state.pos_ned[:2] - p
                err.append(float(np.linalg.norm(d)))
                along.append(float(d @ tangent))
            await asyncio.sleep(0.05)  # 20 Hz
        rms = math.sqrt(np.mean(np.square(err)))
        print(f"streamed circle: RMS {rms:.3f} m, max {max(err):.3f} m over {len(err)} samples; "
              f"mean along the path {np.mean(along):+.3f} m (the lag)")
        assert len(err) > 200 and rms < 0.2, rms

    fly_script(script, timeout=300)


def test_the_script_going_away_is_offboard_loss_after_com_of_loss_t():
    async def script(v, drone):
        loss_t = await drone.param.get_param_float("COM_OF_LOSS_T")
        await drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -4.0, 0.0))
        await drone.action.arm()
        await drone.offboard.start()
        await truth_until(v, _near((0.0, 0.0, -4.0), 0.3), 30)
        drone._stop_mavsdk_server()  # the script and its 20 Hz setpoint stream are gone at once
        t_gone = v.state.t
        while v.status.mode == Mode.OFFBOARD:
            await asyncio.sleep(0.02)
            assert v.state.t - t_gone < loss_t + 2.0, "still in offboard"
        dt = v.state.t - t_gone
        print(f"offboard loss: out of OFFBOARD {dt:.3f} s (simulated) after the script went away; COM_OF_LOSS_T {loss_t:g}")
        assert dt <= loss_t + 0.2, dt
        assert v.status.mode == Mode.HOLD  # COM_OBL_RC_ACT 0 (position) with no sticks: PX4 holds
        s = await truth_until(v, lambda s: np.linalg.norm(s.vel_ned) < 0.2, 10)
        assert s.altitude_m > 3.0

    fly_script(script)
