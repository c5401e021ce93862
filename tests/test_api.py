"""sitl.api: vehicles under a test's clock, the same flight bit for bit, bad use said in one line with nothing left.

Real processes (simulator, controller, adapter) over real zenoh and UDP on
127.0.0.1; the script between the clock's steps is plain pymavlink.
"""

from __future__ import annotations

import asyncio
import os
import socket
import tempfile
import time
from pathlib import Path

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from sitl.api import ConditionTimeout, Fleet, Vehicle, VehicleError, landed, spiral_mission  # noqa: E402

M = mavutil.mavlink


def _children() -> set[int]:
    """Pids of this process's children (from /proc)."""
    me = os.getpid()
    out = set()
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == me:
                out.add(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.fixture
def private_tmp(tmp_path, monkeypatch):
    """The vehicles' temporary folders go here (the machine's /tmp is shared), so leaks can be counted."""
    d = tmp_path / "tmp"
    d.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(d))
    return d


class Script:
    """A pymavlink ground station of a test's own, on the adapter's listening port."""

    def __init__(self, address: str) -> None:
        self.conn = mavutil.mavlink_connection(address, source_system=254, source_component=190, dialect="all")
        deadline = time.monotonic() + 30
        while self.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5) is None:
            self.conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
            assert time.monotonic() < deadline, "no HEARTBEAT from the vehicle"

    def command(self, cmd: int, *params: float) -> int:
        p = list(params) + [0.0] * (7 - len(params))
        for attempt in range(3):
            self.conn.mav.command_long_send(1, 1, cmd, attempt, *p)
            deadline = time.monotonic() + 3
            while time.monotonic() < deadline:
                ack = self.conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
                if ack is not None and ack.command == cmd and ack.target_system == 254:
                    return ack.result
        raise AssertionError(f"no COMMAND_ACK for {cmd}")

    def param_set(self, name: str, value: float) -> float:
        for _ in range(3):
            self.conn.mav.param_set_send(1, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32)
            v = self.conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=3)
            while v is not None and v.param_id != name:
                v = self.conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=3)
            if v is not None:
                return v.param_value
        raise AssertionError(f"no PARAM_VALUE for {name}")

    def close(self) -> None:
        self.conn.close()


def _fly_script(v: Vehicle) -> None:
    """Between the clock's steps: a parameter, arming, a takeoff, a climb, a landing."""
    s = Script(v.mavlink_address)
    try:
        assert s.param_set("MPC_TKO_SPEED", 2.5) == pytest.approx(2.5)
        assert s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
        v.run_for(0.3)  # armed and idle on the ground for a moment
        nan = float("nan")  # param7 is AMSL, as PX4 reads it
        assert s.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, nan, nan, nan, v.home.alt + 4.0) == M.MAV_RESULT_ACCEPTED
        v.run_for(4.0)
        assert v.state.altitude_m > 1.0
        assert s.command(M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_ACCEPTED
    finally:
        s.close()


@pytest.mark.slow
def test_a_pymavlink_script_between_steps_flies_the_same_bit_for_bit(private_tmp):
    """Two vehicles side by side, the same script between run_for calls: the same record, to the bit."""
    with Fleet(2) as fleet:
        assert len({v.keys.prefix for v in fleet}) == 2  # keys, ports and folders of their own
        assert len({v.ports.mavlink_port for v in fleet} | {v.ports.sim_port for v in fleet}) == 4
        assert all(v.state.t == 0.0 and v.state.paused for v in fleet)
        fleet[1].run_for(0.5)  # the clocks are the tests': one runs, the other stands
        assert (fleet[0].t, fleet[1].t) == (0.0, 0.5)
        fleet[0].run_for(0.5)
        for v in fleet:
            _fly_script(v)
        fleet.run_until(lambda f: all(landed(v) for v in f), sim_timeout=60)
        records = [v.record() for v in fleet]
        figs = [v.figures(r) for v, r in zip(fleet, records)]
        assert figs[0].digest == figs[1].digest, "the same script at the same simulated times: the same flight"
        assert len(records[0]["t"]) == len(records[1]["t"]) > 5000
        assert max(records[0]["pos_d"]) < 0.01 and min(records[0]["pos_d"]) < -3.5  # it flew and came back
        texts = [e.text for e in fleet[0].events]
        assert "armed" in texts and any(t.startswith("mode TAKEOFF") for t in texts), texts
        assert fleet[0].gcs.seen.ever_armed  # the fixture's own ground station heard it too
        folders = [v.folder for v in fleet]
    assert not any(f.exists() for f in folders)
    assert not list(private_tmp.iterdir())


def test_bad_use_is_one_line_naming_the_thing_and_leaves_nothing(private_tmp, tmp_path):
    before = _children()
    bad = tmp_path / "broken.waypoints"
    bad.write_text("QGC WPL 110\n0\t1\t0\t16\tnot-a-number\n")
    with pytest.raises(VehicleError, match=r"broken\.waypoints"):
        Vehicle(bad)
    with pytest.raises(VehicleError, match=r"no-such\.plan: no such mission file"):
        Vehicle(tmp_path / "no-such.plan")
    with pytest.raises(VehicleError, match=r"controller 'wang_su_typo': no such controller \(one of .*se3"):
        Vehicle(controller="wang_su_typo")
    with pytest.raises(VehicleError, match=r"estimator 'ekf' flies on the sensors"):
        Vehicle(estimator="ekf", sensors=False)
    with pytest.raises(VehicleError, match=r"wind 'gale'"):
        Vehicle(wind="gale")
    with pytest.raises(VehicleError, match=r"seed -1"):
        Vehicle(seed=-1)
    with pytest.raises(VehicleError, match=r"disturbance 'gale'"):
        Vehicle(disturbance="gale")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as held:
        held.bind(("127.0.0.1", 0))
        port = held.getsockname()[1]
        with pytest.raises(VehicleError, match=rf"gcs_port {port}: UDP port 127.0.0.1:{port} is in use"):
            Vehicle(gcs_port=port)
        with pytest.raises(VehicleError, match=rf"mavlink_port {port}: .* in use"):
            Vehicle(mavlink_port=port)
    assert _children() == before  # nothing was started
    assert not list(private_tmp.iterdir())  # no folder left


@pytest.mark.slow
def test_run_until_that_never_holds_names_it_and_close_leaves_nothing(private_tmp):
    v = Vehicle(spiral_mission())
    pids = [mp.pid for mp in v._stack.processes]
    folder = v.folder
    try:
        assert all(_alive(p) for p in pids)
        with pytest.raises(ConditionTimeout, match=r"run_until\(lambda v: v\.state\.altitude_m > 50\): still false "
                                                   r"after 1\.5 s of simulated time \(t = 0\.000 \.\. 1\.500 s"):
            v.run_until(lambda v: v.state.altitude_m > 50, sim_timeout=1.5)
        with pytest.raises(ConditionTimeout, match=r"run_until\(landed\)"):
            v.run_until(landed, sim_timeout=0.2)
        assert v.t == pytest.approx(1.7)  # the clock stands where the last look was
        # free-running from here: the clock moves on its own, pause() stands it still again
        v.resume()
        t0 = v.t
        deadline = time.monotonic() + 30
        while v.state.t < t0 + 0.2:
            assert time.monotonic() < deadline
            time.sleep(0.05)
        assert not v.state.paused
        st = v.pause()
        assert st.paused and v.state.t == st.t and v.status.seq == st.seq
        assert not v.status.armed
        v.gcs.arm(check=True)  # while the clock stands: the status says so at once, the clock has not moved
        assert v.status.armed and v.state.seq == st.seq
        rec = v.record()  # mid-run, through the flush
        assert rec["seq"][-1] == st.seq - 1 and len(rec["seq"]) == st.seq
    finally:
        v.close()
    assert not any(_alive(p) for p in pids)
    assert not folder.exists() and not list(private_tmp.iterdir())


@pytest.mark.slow
def test_mavsdk_connects_at_its_address_and_arms(private_tmp):
    import mavsdk

    with Vehicle(speed=1.0) as v:  # MAVSDK keeps wall-clock timers: run free

        async def script() -> bool:
            drone = mavsdk.System(port=_free_tcp())
            await drone.connect(system_address=v.mavsdk_address)
            async for state in drone.core.connection_state():
                if state.is_connected:
                    break
            await drone.action.arm()
            async for armed in drone.telemetry.armed():
                if armed:
                    return True
            return False

        assert asyncio.run(asyncio.wait_for(script(), 60))
        assert v.status.armed


def _free_tcp() -> int:
    from controller.transport.ports import free_tcp_port

    return free_tcp_port()


@pytest.mark.slow
def test_estimate_is_the_ekfs_view_and_check_alive_names_a_dead_process(private_tmp):
    """Vehicle.estimate: the EKF's last report at (nearly) the standing clock, near the truth; None on the truth."""
    import signal

    with Vehicle(estimator="ekf", sensors=True) as v:
        assert v.gcs.arm().result == M.MAV_RESULT_ACCEPTED
        assert v.gcs.takeoff(5.0).result == M.MAV_RESULT_ACCEPTED
        st = v.run_for(8.0)
        e = v.estimate
        assert e is not None and 0.0 <= st.t - e.t < 0.1, (st.t, e and e.t)
        assert abs(e.x[2] - st.pos_ned[2]) < 1.0 and st.altitude_m > 4.0  # the estimate flew with the vehicle
        v.check_alive()  # all three running: nothing to say
        ctl = next(mp for mp in v._stack.processes if mp.name.startswith("controller"))
        os.kill(ctl.proc.pid, signal.SIGKILL)
        ctl.proc.wait(10)
        with pytest.raises(VehicleError, match="controller"):
            v.check_alive()
    with Vehicle() as v:
        v.run_for(1.0)
        assert v.estimate is None  # the controller flies the truth: no estimator to report
