"""MAVSDK-Python's ``log_files`` plugin (the gRPC API, ``mavsdk<4``) lists and downloads the vehicle's flight logs.

As a PX4 user fetches the logs of a flight: ``get_entries()`` then
``download_log_file(entry, path)`` against a running stack; the downloaded
file is the log on the controller's side, byte for byte. Once on a stepped
stack (the clock stands while MAVSDK downloads, so the logs do not grow
meanwhile; MAVSDK keeps wall-clock timers, which the stepped clock does not
stop), once on ``vtol-sitl up`` itself, flown by MAVSDK in real time.
"""

from __future__ import annotations

import asyncio
import datetime as dt
import os
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest
from mavsdk_harness import first

from controller.transport.ports import free_tcp_port, free_udp_port
from sitl.api import Vehicle, landed

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from mavsdk.log_files import LogFilesError

pytestmark = pytest.mark.slow


def _fly_twice(v: Vehicle) -> None:
    """Two short armed flights: takeoff, land, disarm (COM_DISARM_LAND)."""
    for _ in range(2):
        v.gcs.arm(check=True)
        v.run_for(0.2)
        v.gcs.takeoff(2.5, check=True)
        v.run_for(3.0)
        v.gcs.land(check=True)
        v.run_until(landed, 60)
        v.run_for(0.5)


def test_log_files_lists_and_downloads_every_log_of_a_stack_byte_for_byte(tmp_path):
    with Vehicle(px4_logs=True, artifacts=tmp_path / "vehicle") as v:
        _fly_twice(v)
        v.record()  # the controller writes out what it holds

        async def script():
            drone = await connect_plain(v)
            try:
                entries = await drone.log_files.get_entries()
                got = []
                for e in entries:
                    dst = tmp_path / f"log{e.id}.ulg"
                    async for _ in drone.log_files.download_log_file(e, str(dst)):
                        pass
                    got.append((e, dst.read_bytes()))
                with pytest.raises(LogFilesError):  # an existing file is not overwritten
                    async for _ in drone.log_files.download_log_file(entries[0], str(tmp_path / "log0.ulg")):
                        pass
                return got
            finally:
                drone._stop_mavsdk_server()

        got = asyncio.run(asyncio.wait_for(script(), 300))
        on_disk = [v.px4_log_paths[0], v.ulog, v.px4_log_paths[1]]  # oldest first: the listing's order
        assert [e.id for e, _ in got] == [0, 1, 2]
        assert [e.size_bytes for e, _ in got] == [p.stat().st_size for p in on_disk]
        assert [data for _, data in got] == [p.read_bytes() for p in on_disk]
        assert got[0][0].date == "2025-01-01T12:00:00Z"  # the log's UTC start (sitl.api.options.UTC_START + 0 s)
        second = dt.datetime.strptime(v.px4_log_paths[1].parent.name + v.px4_log_paths[1].stem,
                                      "%Y-%m-%d%H_%M_%S").strftime("%Y-%m-%dT%H:%M:%SZ")
        assert got[2][0].date == second


async def connect_plain(v: Vehicle):
    """A connected ``System`` (the harness's ``connect`` also waits for a global position: not needed here)."""
    return await _system(v.mavsdk_address)


async def _system(address: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from mavsdk import System
    drone = System(port=free_tcp_port())
    await drone.connect(system_address=address)
    await first(drone.core.connection_state(), lambda s: s.is_connected, 60)
    return drone


ROOT = Path(__file__).resolve().parents[1]


def test_log_files_downloads_the_log_of_a_flight_of_vtol_sitl_up_byte_for_byte(tmp_path):
    """``vtol-sitl up`` as a user starts it, MAVSDK listening where the adapter sends (the ground station's
    port): take off, land, disarm (the log closes), then list and download it."""
    gcs = free_udp_port()
    proc = subprocess.Popen([sys.executable, "-m", "sitl.cli", "up", "--logs", str(tmp_path / "up"), "--gcs-port",
                             str(gcs), "--no-mavsdk"], cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while "Ctrl-C stops" not in proc.stdout.readline():
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()

        async def script():
            from mavsdk.telemetry import FlightMode

            drone = await _system(f"udpin://127.0.0.1:{gcs}")
            try:
                await first(drone.telemetry.health(), lambda h: h.is_global_position_ok and h.is_home_position_ok, 90)
                await drone.action.set_takeoff_altitude(2.5)
                await drone.action.arm()
                await drone.action.takeoff()
                await first(drone.telemetry.flight_mode(), lambda m: m == FlightMode.HOLD, 90)
                await drone.action.land()
                await first(drone.telemetry.armed(), lambda a: not a, 120)  # landed, disarmed: the log is closed
                entries = await drone.log_files.get_entries()
                got = []
                for e in entries:
                    dst = tmp_path / f"log{e.id}.ulg"
                    async for _ in drone.log_files.download_log_file(e, str(dst)):
                        pass
                    got.append((e, dst.read_bytes()))
                return got
            finally:
                drone._stop_mavsdk_server()

        got = asyncio.run(asyncio.wait_for(script(), 480))
        (on_disk,) = sorted((tmp_path / "up" / "log").glob("*/*.ulg"))  # one armed flight, one log (SDLOG_MODE 0)
        assert [e.id for e, _ in got] == [0]
        assert got[0][0].size_bytes == on_disk.stat().st_size > 10_000
        assert got[0][1] == on_disk.read_bytes()
        assert got[0][0].date == dt.datetime.strptime(on_disk.parent.name + on_disk.stem, "%Y-%m-%d%H_%M_%S") \
            .strftime("%Y-%m-%dT%H:%M:%SZ")  # named by the wall clock's UTC time at arming
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.communicate()
