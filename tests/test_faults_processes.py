"""Dead processes: kill the controller, the adapter or the simulator of a running stack.

Real processes (tests/link_harness.py ``RestartableStack``), killed with SIGKILL (no
goodbye: only zenoh liveliness tells the others). Timings are printed.

- Controller killed while the vehicle hovers: the adapter says so
  (STATUSTEXT "controller lost", HEARTBEAT system_status CRITICAL) within
  1 s, the simulator holds the state (the position stops changing),
  a restarted controller takes over where the vehicle is and flies it
  (a land command brings it down).
- Adapter killed during a mission: simulation and control go on (the
  vehicle keeps flying), a restarted adapter is found again by a ground
  station, which downloads the same mission.
- Simulator killed: the adapter says so; with ``--on-sim-loss exit`` the
  controller and the adapter exit (status 3) saying why; with the default
  ``wait`` both stay up and carry on when a simulator comes back.
- Network exposure: every socket the three processes listen on (TCP) or hold
  (UDP) is bound to loopback.

tests/test_link_faults.py (the adapter's own fault tests) flies whole
missions through the same kills; these are the short versions plus the
simulator's loss.
"""

from __future__ import annotations

import math
import stat
import time
from pathlib import Path

import pytest
from link_harness import HOME, fields, ground_station, item, stack, wait_heartbeat, wait_ready
from procfs import net_sockets
from pymavlink.dialects.v20 import common as M

pytestmark = pytest.mark.faults


def _takeoff(gcs, alt=3.0):
    gcs.arm(check=True)
    gcs.takeoff(alt, check=True)
    assert gcs.wait("LOCAL_POSITION_NED", 60.0, lambda m: m.z < -0.85 * alt) is not None


def _pos(gcs):
    gcs.drain()
    m = gcs.wait("LOCAL_POSITION_NED", 3.0)
    assert m is not None
    return m


def test_controller_killed_reported_within_1s_sim_holds_restart_flies(tmp_path):
    with stack(tmp_path, speed=1.0) as s:
        gcs = ground_station(s.gcs_port)
        try:
            wait_ready(gcs, s.procs["link"])
            _takeoff(gcs)
            gcs.drain()
            t0 = time.monotonic()
            s.kill("controller")
            txt = gcs.wait("STATUSTEXT", 3.0, lambda m: "controller lost" in m.text)
            t_text = time.monotonic() - t0
            hb = gcs.wait("HEARTBEAT", 3.0, lambda m: m.system_status == M.MAV_STATE_CRITICAL)
            t_hb = time.monotonic() - t0
            print(f"\ncontroller killed: STATUSTEXT after {t_text:.2f} s, CRITICAL heartbeat after {t_hb:.2f} s")
            assert txt is not None and txt.severity <= M.MAV_SEVERITY_CRITICAL and t_text < 1.0
            assert hb is not None and t_hb < 1.0
            # The simulator holds: the state does not move while no command comes.
            time.sleep(0.3)
            a = _pos(gcs)
            time.sleep(1.5)
            b = _pos(gcs)
            assert a.z < -2.0 and math.dist((a.x, a.y, a.z), (b.x, b.y, b.z)) < 1e-3
            assert s.procs["sim"].alive and s.procs["link"].alive
            # A restarted controller takes over where the vehicle is, and flies it: land.
            s.start("controller")
            t1 = time.monotonic()
            assert gcs.wait("HEARTBEAT", 60.0, lambda m: m.system_status == M.MAV_STATE_ACTIVE) is not None
            print(f"controller restarted: ACTIVE again after {time.monotonic() - t1:.1f} s")
            c = _pos(gcs)
            assert abs(c.z - b.z) < 0.5  # it held the vehicle where it was, no drop
            gcs.land(timeout=10.0, check=True)
            assert gcs.wait("EXTENDED_SYS_STATE", 60.0,
                            lambda m: m.landed_state == M.MAV_LANDED_STATE_ON_GROUND) is not None
            assert "Traceback" not in s.log("link") + s.log("sim") + s.log("controller")
        finally:
            gcs.close()


def test_adapter_killed_flight_goes_on_and_a_ground_station_reconnects(tmp_path):
    mission = [
        item(0, M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL_INT, lat=HOME[0], lon=HOME[1], z=HOME[2]),
        item(1, M.MAV_CMD_NAV_TAKEOFF, lat=0, lon=0, z=3.0),
        item(2, M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_LOCAL_NED, lat=30.0, lon=0.0, z=-3.0),
        item(3, M.MAV_CMD_NAV_LAND, lat=0, lon=0, z=0.0),
    ]
    with stack(tmp_path, speed=1.0) as s:
        gcs = ground_station(s.gcs_port)
        try:
            wait_ready(gcs, s.procs["link"])
            gcs.upload(mission, check=True)
            reference = [fields(m) for m in gcs.download()]
            gcs.arm(check=True)
            gcs.start_mission(check=True)
            assert gcs.wait("LOCAL_POSITION_NED", 60.0, lambda m: m.x > 2.0) is not None  # on the way
            before = _pos(gcs)
            s.kill("link")
            time.sleep(3.0)
            assert s.procs["sim"].alive and s.procs["controller"].alive
        finally:
            gcs.close()
        s.start("link")
        gcs = ground_station(s.gcs_port)  # a ground station (again) on the usual port
        try:
            t0 = time.monotonic()
            wait_heartbeat(gcs, s.procs["link"], 60.0)
            print(f"\nadapter restarted: heartbeat after {time.monotonic() - t0:.1f} s")
            after = _pos(gcs)
            print(f"flew on while the adapter was down: x {before.x:.1f} -> {after.x:.1f} m")
            assert after.x > before.x + 1.0  # simulation and control went on
            hb = gcs.wait("HEARTBEAT", 5.0, lambda m: m.system_status == M.MAV_STATE_ACTIVE)
            assert hb is not None and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
            assert [fields(m) for m in gcs.download()] == reference
            assert "Traceback" not in s.log("link")
        finally:
            gcs.close()


@pytest.mark.parametrize("policy", ["exit", "wait"])
def test_simulator_killed_the_others_say_so_and_exit_or_wait(tmp_path, policy):
    flag = ("--on-sim-loss", policy)
    with stack(tmp_path, speed=1.0, link_args=flag, controller_args=flag) as s:
        gcs = ground_station(s.gcs_port)
        try:
            wait_ready(gcs, s.procs["link"])
            gcs.drain()
            t0 = time.monotonic()
            s.kill("sim")
            txt = gcs.wait("STATUSTEXT", 5.0, lambda m: "simulator lost" in m.text)
            print(f"\nsimulator killed ({policy}): STATUSTEXT after {time.monotonic() - t0:.2f} s")
            assert txt is not None
            if policy == "exit":
                rc = {}
                for role in ("controller", "link"):
                    try:
                        rc[role] = s.procs[role].proc.wait(15)
                    except Exception:
                        rc[role] = None
                print(f"exit codes: {rc} after {time.monotonic() - t0:.1f} s")
                assert rc == {"controller": 3, "link": 3}
                for role in ("controller", "link"):
                    log = s.log(role)
                    assert "simulator lost" in log and "Traceback" not in log, log[-2000:]
            else:
                hb = gcs.wait("HEARTBEAT", 3.0, lambda m: m.system_status == M.MAV_STATE_CRITICAL)
                assert hb is not None
                time.sleep(3.0)
                assert s.procs["controller"].alive and s.procs["link"].alive
                s.start("sim")
                assert gcs.wait("STATUSTEXT", 60.0, lambda m: "simulator connected" in m.text) is not None
                assert gcs.wait("HEARTBEAT", 30.0, lambda m: m.system_status == M.MAV_STATE_STANDBY) is not None
                assert gcs.wait("GLOBAL_POSITION_INT", 5.0) is not None
                assert gcs.arm().result == M.MAV_RESULT_ACCEPTED
                assert "Traceback" not in s.log("link") + s.log("controller")
        finally:
            gcs.close()


def _listening(pid: int) -> list[tuple[str, str, int]]:
    """(proto, local ip, port) of every TCP listen / UDP socket the process holds (from /proc)."""
    return [(proto, ip, port) for proto, ip, port, state, _ in net_sockets(pid)
            if not proto.startswith("tcp") or state == "0A"]  # 0A: LISTEN


def test_every_process_binds_loopback_only(tmp_path):
    with stack(tmp_path, speed=1.0) as s:
        gcs = ground_station(s.gcs_port)
        try:
            wait_ready(gcs, s.procs["link"])
            seen = {role: _listening(p.pid) for role, p in s.procs.items()}
        finally:
            gcs.close()
        sock = Path(s.topo.sim_socket_endpoint.split("/", 1)[1])
        sock_mode = stat.S_IMODE(sock.stat().st_mode)  # the lockstep pair's unix socket
    print(f"\nsockets: {seen}, {sock}: {sock_mode:o}")
    assert seen["sim"] and seen["link"]  # the sim listens for zenoh, the adapter has its UDP socket
    assert sock_mode & 0o077 == 0  # other users cannot connect to it
    for role, socks in seen.items():
        for proto, ip, port in socks:
            assert ip in ("127.0.0.1", "::1"), (role, proto, ip, port)
