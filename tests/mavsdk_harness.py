"""MAVSDK-Python (the gRPC API, ``mavsdk<4``) against a real-time :class:`sitl.api.Vehicle`.

MAVSDK keeps wall-clock timers (heartbeats, offboard resends, timeouts), so
these vehicles run free at real time (``speed=1``). What a script is told
comes from MAVSDK; what the vehicle really did is read from the simulator's
true state (:attr:`sitl.api.Vehicle.state`).
"""

from __future__ import annotations

import asyncio
import math
import warnings

import numpy as np

from controller.transport.ports import free_tcp_port
from link.attitude import euler
from sitl.api import Vehicle

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # the package's notice that its name moves to mavsdk-grpc
    import mavsdk  # noqa: F401
    from mavsdk import System

__all__ = ["fly_script", "connect", "first", "take_off", "truth_until", "truth_samples", "send_sticks", "yaw_deg", "geodetic",
           "horizontal"]


def fly_script(script, *, timeout: float = 240.0, **vehicle_options) -> None:
    """Run ``await script(v, drone)`` against a fresh real-time vehicle and a connected MAVSDK ``System``.

    The vehicle flies on the EKF and the simulated sensors, as ``vtol-sitl up`` does.
    """
    options = {"estimator": "ekf", "sensors": True, **vehicle_options}
    with Vehicle(speed=1.0, **options) as v:

        async def main() -> None:
            drone = await connect(v)
            try:
                await script(v, drone)
            finally:
                drone._stop_mavsdk_server()

        try:
            asyncio.run(asyncio.wait_for(main(), timeout))
        except BaseException as e:  # what the vehicle said and where it is, for a failure read from a CI log
            try:
                said = "\n".join(f"  {ev.source}: {ev.text}" for ev in v.events[-40:])
                s, st = v.state, v.status
                e.add_note(f"vehicle at t = {s.t:.2f} s: pos_ned {[round(float(x), 2) for x in s.pos_ned]}, "
                           f"mode {st.mode!r}, armed {st.armed}; its last events:\n{said}")
            except Exception as why:  # a stack that is gone says nothing more
                e.add_note(f"(the vehicle could not be read: {why})")
            raise


async def connect(v: Vehicle) -> System:
    """A ``System`` with its own mavsdk_server, connected, with a global position and home (PX4's health)."""
    drone = System(port=free_tcp_port())
    await drone.connect(system_address=v.mavsdk_address)
    await first(drone.core.connection_state(), lambda s: s.is_connected, 60)
    await first(drone.telemetry.health(), lambda h: h.is_global_position_ok and h.is_home_position_ok, 60)
    return drone


async def first(stream, pred, timeout: float = 30.0):
    """The first item of a MAVSDK telemetry stream for which ``pred`` holds."""

    async def look():
        async for item in stream:
            if pred(item):
                return item

    return await asyncio.wait_for(look(), timeout)


async def take_off(v: Vehicle, drone: System, altitude: float) -> None:
    """Arm and take off to ``altitude`` m as a script does; back once PX4 shows Hold and the vehicle is at rest there."""
    from mavsdk.telemetry import FlightMode

    await drone.action.set_takeoff_altitude(altitude)
    await drone.action.arm()
    await drone.action.takeoff()
    await first(drone.telemetry.flight_mode(), lambda m: m == FlightMode.TAKEOFF, 10)
    await first(drone.telemetry.flight_mode(), lambda m: m == FlightMode.HOLD, 60)  # PX4: Hold once up
    await truth_until(v, lambda s: abs(s.altitude_m - altitude) < 0.3 and np.linalg.norm(s.vel_ned) < 0.3, 20)


async def _truth(v: Vehicle):
    """The vehicle's true state, read off the event loop (a blocking query of the simulator)."""
    return await asyncio.get_running_loop().run_in_executor(None, lambda: v.state)


async def truth_until(v: Vehicle, pred, timeout: float, period: float = 0.1):
    """Poll the true state until ``pred(state)``; the state. Raises AssertionError on timeout."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout
    while True:
        s = await _truth(v)
        if pred(s):
            return s
        if loop.time() > deadline:
            raise AssertionError(f"true state never met the condition in {timeout:g} s (last: pos_ned "
                                 f"{np.round(s.pos_ned, 2).tolist()}, t {s.t:.1f} s)")
        await asyncio.sleep(period)


async def truth_samples(v: Vehicle, duration: float, period: float = 0.1) -> list:
    """The true state every ``period`` s of wall time until ``duration`` s of simulated time have passed.

    On simulated time, so a starved machine (the vehicle behind real time) still samples the same stretch of
    the flight.
    """
    out = [await _truth(v)]
    end = out[0].t + duration
    while out[-1].t < end:
        await asyncio.sleep(period)
        out.append(await _truth(v))
    return out


async def send_sticks(v: Vehicle, drone: System, x: float, y: float, z: float, r: float, duration: float) -> None:
    """MANUAL_CONTROL through MAVSDK at 20 Hz of wall time for ``duration`` s of simulated time."""
    end = (await _truth(v)).t + duration
    while (await _truth(v)).t < end:
        await drone.manual_control.set_manual_control_input(x, y, z, r)
        await asyncio.sleep(0.05)


def yaw_deg(s) -> float:
    return math.degrees(euler(s.sigma)[2])


def geodetic(v: Vehicle, north: float, east: float, up: float) -> tuple[float, float, float]:
    """(lat, lon, m AMSL) of a point ``up`` m above home, in the vehicle's home frame."""
    return v.home.to_geodetic(north, east, -up)


def horizontal(s, north: float, east: float) -> float:
    """m between the vehicle and a point, horizontally."""
    return float(math.hypot(s.pos_ned[0] - north, s.pos_ned[1] - east))
