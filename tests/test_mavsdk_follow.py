"""MAVSDK-Python's follow_me plugin, unmodified, flies this vehicle's AUTO.FOLLOW_TARGET as it flies PX4's.

A script as MAVSDK's follow_me example is written (set the config, start,
stream the target's locations), the target going round a circle at 2 m/s;
then the script goes away and the vehicle holds by the target's last
estimate, in follow, as PX4 does. Checked on the simulator's true state; the
target is placed by the simulated time the script reads, so a slow machine
moves the target and the vehicle alike.
"""

from __future__ import annotations

import asyncio
import math

import numpy as np
import pytest
from mavsdk_harness import first, fly_script, geodetic, take_off, yaw_deg

from controller.autopilot.modes.follow import STALE_S
from controller.model.enums import Mode
from mavsdk.follow_me import Config, TargetLocation
from mavsdk.telemetry import FlightMode

pytestmark = pytest.mark.slow

HEIGHT, DISTANCE, ANGLE = 10.0, 6.0, 135.0  # m, m, deg: behind the target, to its right
RADIUS, SPEED = 15.0, 2.0  # m, m/s: the target's circle
JOIN_S, STRAIGHT_S = 15.0, 8.0  # s: streamed before the lap is judged; along a straight line before the loss


def _target(t: float) -> tuple[np.ndarray, np.ndarray]:
    """The target at ``t`` s after it starts (NED about home, at home's altitude): a lap, then straight on."""
    w = SPEED / RADIUS
    lap = 2.0 * math.pi / w
    a = w * min(t, lap)
    p = np.array([RADIUS * math.sin(a), RADIUS * (1.0 - math.cos(a)), 0.0])
    v = SPEED * np.array([math.cos(a), math.sin(a), 0.0])
    if t > lap:
        p = p + v * (t - lap)
    return p, v


def _geometry(s, p, v):
    """Horizontal distance to the target (m), height above it (m), heading error to it (deg)."""
    d = p[0:2] - s.pos_ned[0:2]
    facing = math.remainder(math.degrees(math.atan2(d[1], d[0])) - yaw_deg(s), 360.0)
    return float(np.linalg.norm(d)), float(p[2] - s.pos_ned[2]), facing


def test_follow_me_keeps_distance_height_and_faces_a_circling_target_then_holds_when_the_script_goes():
    lap_s = 2.0 * math.pi * RADIUS / SPEED

    async def script(v, drone):
        loop = asyncio.get_running_loop()

        async def state():
            return await loop.run_in_executor(None, lambda: v.state)

        await take_off(v, drone, HEIGHT)
        await drone.follow_me.set_config(Config(HEIGHT, DISTANCE, 0.1, Config.FollowAltitudeMode.CONSTANT, 5.0, ANGLE))
        for name, value in (("FLW_TGT_HT", HEIGHT), ("FLW_TGT_DST", DISTANCE), ("FLW_TGT_FA", ANGLE)):
            assert await drone.param.get_param_float(name) == pytest.approx(value)  # PX4's parameters
        await drone.follow_me.start()
        await first(drone.telemetry.flight_mode(), lambda m: m == FlightMode.FOLLOW_ME, 10)
        t0 = (await state()).t
        judged = []
        while True:  # stream the target's location at 10 Hz, as the example does from its location provider
            s = await state()
            t = s.t - t0
            p, vel = _target(t)
            if JOIN_S <= t <= JOIN_S + lap_s:
                judged.append((t, *_geometry(s, p, vel)))
            if t > JOIN_S + lap_s + STRAIGHT_S:
                break
            lat, lon, alt = geodetic(v, p[0], p[1], 0.0)
            await drone.follow_me.set_target_location(TargetLocation(lat, lon, alt, vel[0], vel[1], 0.0))
            t_sent = t
            await asyncio.sleep(0.1)
        ts, g = np.array([j[0] for j in judged]), np.array([j[1:] for j in judged])
        print(f"over a lap ({len(g)} samples): distance {g[:, 0].min():.2f} .. {g[:, 0].max():.2f} m, height "
              f"{g[:, 1].min():.2f} .. {g[:, 1].max():.2f} m, facing within {np.abs(g[:, 2]).max():.1f} deg")
        # the whole lap, on simulated time: from its start to its end, no second unseen
        assert ts[0] - JOIN_S < 0.5 and JOIN_S + lap_s - ts[-1] < 0.5 and np.diff(ts).max() < 1.0
        assert np.all(np.abs(g[:, 0] - DISTANCE) < 1.0) and np.all(np.abs(g[:, 1] - HEIGHT) < 1.0)
        assert np.all(np.abs(g[:, 2]) < 10.0)

        drone._stop_mavsdk_server()  # the script and its stream are gone at once
        s = await state()
        p_last, v_last = _target(t_sent)
        frozen = p_last + STALE_S * v_last  # PX4's estimate goes on 3 s along its velocity, then stands still
        t_gone = s.t
        while s.t - t_gone < 15.0:  # no failsafe, no mode change: it stays in follow
            assert v.status.mode == Mode.FOLLOW, f"left follow {s.t - t_gone:.1f} s after the stream went"
            await asyncio.sleep(0.2)
            s = await state()
        held = [s]
        while held[-1].t - s.t < 2.0:  # 2 s of simulated time at rest
            await asyncio.sleep(0.1)
            held.append(await state())
        moved = max(float(np.linalg.norm(h.pos_ned - held[0].pos_ned)) for h in held)
        dist, height, facing = _geometry(held[-1], frozen, v_last)
        print(f"target lost: at rest {dist:.2f} m from its last estimate, {height:.2f} m above, facing within "
              f"{facing:.1f} deg, moved {moved:.3f} m in 2 s")
        assert moved < 0.2 and np.linalg.norm(held[-1].vel_ned) < 0.1
        assert abs(dist - DISTANCE) < 1.0 and abs(height - HEIGHT) < 1.0 and abs(facing) < 10.0

    fly_script(script, timeout=300)
