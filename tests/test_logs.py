"""The flight log of a real flight, as PX4's tools read it, and ``vtol-sitl log`` (sitl.logs) against the record.

A short stepped flight (the three processes, the EKF on the simulated
sensors, as ``vtol-sitl fly`` flies) covers on one flight what the slow test
checks on every shipped mission flown by ``vtol-sitl fly``: pyulog reads the
log whole, ``PX4ULog.add_roll_pitch_yaw`` (Flight Review's first step)
works, every topic and field of the list is there with times that never go
back, pyulog's command-line tools take it, ``ulog2csv``'s positions are the
record's to float32, and ``vtol-sitl log`` says what the record says.
"""

from __future__ import annotations

import csv
import json
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pyulog
from pyulog.px4 import PX4ULog
from controller.flightlog.reader import read_ulog
from controller.flightlog.topics import BY_NAME
from controller.transport.record import read_record
from sitl import logs, report
from sitl.api import Vehicle, landed
from sitl.fly import fly_mission
from sitl.runtime.launcher import child_env
from link.spiral_mission import SpiralMissionSpec, spiral_mission

REPO = Path(__file__).resolve().parents[1]
MISSIONS = sorted(p for p in (REPO / "missions").iterdir() if p.suffix in (".waypoints", ".plan"))

#: The topics and fields a PX4 user's tools look for (Flight Review's standard plots and their info).
EXPECTED = {
    "vehicle_local_position": ["x", "y", "z", "vx", "vy", "vz", "xy_valid", "z_valid", "v_xy_valid", "v_z_valid",
                               "ref_lat", "ref_lon", "ref_alt", "heading", "eph", "epv"],
    "vehicle_local_position_setpoint": ["x", "y", "z", "vx", "vy", "vz", "yaw", "acceleration[0]", "thrust[2]"],
    "vehicle_attitude": [f"q[{i}]" for i in range(4)],
    "vehicle_attitude_setpoint": [f"q_d[{i}]" for i in range(4)] + ["thrust_body[2]", "yaw_sp_move_rate"],
    "vehicle_angular_velocity": [f"xyz[{i}]" for i in range(3)],
    "vehicle_rates_setpoint": ["roll", "pitch", "yaw"],
    "vehicle_thrust_setpoint": [f"xyz[{i}]" for i in range(3)],
    "vehicle_torque_setpoint": [f"xyz[{i}]" for i in range(3)],
    "actuator_motors": [f"control[{i}]" for i in range(4)],
    "battery_status": ["voltage_v", "current_a", "discharged_mah", "remaining"],
    "vehicle_status": ["nav_state", "arming_state", "failsafe"],
    "vehicle_gps_position": ["latitude_deg", "longitude_deg", "altitude_msl_m", "eph", "epv", "fix_type",
                             "satellites_used", "vel_m_s", "time_utc_usec"],
    "sensor_combined": [f"gyro_rad[{i}]" for i in range(3)] + [f"accelerometer_m_s2[{i}]" for i in range(3)],
    "estimator_status": ["pos_test_ratio", "vel_test_ratio", "hgt_test_ratio", "hdg_test_ratio"],
    "estimator_innovation_test_ratios": ["gps_hpos[0]", "gps_vpos", "baro_vpos"],
    "vehicle_global_position": ["lat", "lon", "alt"],
    "vehicle_local_position_groundtruth": ["x", "y", "z", "vx", "vy", "vz"],
    "vehicle_attitude_groundtruth": [f"q[{i}]" for i in range(4)],
    "vehicle_angular_velocity_groundtruth": [f"xyz[{i}]" for i in range(3)],
    "vtol_disturbance": ["eso_accel_ned[0]", "true_accel_ned[2]", "eso_rot_body[0]", "true_rot_body[2]"],
    "vtol_control_law": ["variant", "hover_thrust_n", "mpc_thr_hover", "torque_max_nm"],
}


def documented() -> dict[str, set[str]]:
    """Each topic docs/logs.md lists under "What a log holds" -> the fields it names for it (a backticked
    name that is a field of a topic named in the same table row or list item; an array, each element)."""
    text = (REPO / "docs" / "logs.md").read_text()
    section = text[text.index("### What a log holds"):text.index("### Flight Review's standard plots")]
    out: dict[str, set[str]] = {}
    for block in re.split(r"\n(?=\| `|- `)|\n\n", section):
        names = re.findall(r"`([^`]+)`", block)
        topics = [n for n in names if n in BY_NAME]
        for t in topics:
            out.setdefault(t, set())
        for n in names:
            m = re.fullmatch(r"([a-z_0-9]+)(?:\[\d+\])?", n)
            for t in topics if m else ():
                f = next((f for f in BY_NAME[t].fields if f.name == m.group(1)), None)
                if f is not None:
                    out[t] |= {f"{f.name}[{i}]" for i in range(f.count)} if f.count else {f.name}
    return out


INFO = {"sys_name": "PX4", "ver_hw": "PX4_SITL", "ver_sw_release": 0x010F04FF, "ver_data_format": 2, "time_ref_utc": 0}


def _tool(name: str, *args) -> subprocess.CompletedProcess:
    """One of pyulog's console scripts, as a user runs it."""
    exe = shutil.which(name) or str(Path(sys.executable).parent / name)
    return subprocess.run([exe, *args], capture_output=True, text=True, timeout=300, env=child_env())


def check_log(path: Path, record: dict, tmp: Path) -> pyulog.ULog:
    """Every check of the module docstring on one flight's log and record (the topics and fields: those the
    page lists, :func:`documented`, and those Flight Review plots, :data:`EXPECTED`)."""
    u = pyulog.ULog(str(path))
    assert not u.file_corruption
    PX4ULog(u).add_roll_pitch_yaw()
    doc = documented()
    for topic in set(doc) | set(EXPECTED):
        d = u.get_dataset(topic).data
        missing = [f for f in doc.get(topic, set()) | set(EXPECTED.get(topic, ())) if f not in d]
        assert not missing, (topic, missing)
    for d in u.data_list:
        assert np.all(np.diff(d.data["timestamp"].astype(np.int64)) >= 0), d.name
    assert {k: u.msg_info_dict[k] for k in INFO} == INFO
    assert len(u.msg_info_dict["ver_sw"]) == 40 and u.msg_info_dict["sys_os_name"]
    assert u.initial_parameters["MAV_TYPE"] == 2 and u.initial_parameters["SYS_AUTOSTART"] == 4001
    assert u.initial_parameters["SDLOG_MODE"] == 0
    for tool in ("ulog_info", "ulog_messages", "ulog_params"):
        r = _tool(tool, str(path))
        assert r.returncode == 0 and r.stdout, (tool, r.stderr)
    out = tmp / "csv"
    out.mkdir(exist_ok=True)
    r = _tool("ulog2csv", "-m", "vehicle_local_position_groundtruth", "-o", str(out), str(path))
    assert r.returncode == 0, r.stderr
    (name,) = [p for p in out.iterdir() if p.name.endswith("vehicle_local_position_groundtruth_0.csv")]
    with open(name) as f:
        rows = list(csv.DictReader(f))
    us = np.round(np.asarray(record["t"]) * 1e6).astype(np.int64)
    at = {int(t): i for i, t in enumerate(us)}
    matched = 0
    for row in rows:
        i = at.get(int(row["timestamp"]))
        if i is None:
            continue  # a step the simulator's part of the record does not hold (its last)
        matched += 1
        for axis, col in zip("xyz", ("pos_n", "pos_e", "pos_d")):
            assert np.float32(row[axis]) == np.float32(record[col][i]), (row["timestamp"], axis)
    assert matched >= len(rows) - 1 and matched > 10
    return u


def check_figures(path: Path, record: dict) -> report.LogFigures:
    """``vtol-sitl log``'s figures are the record's at the log's setpoint samples (float32 as the log has them)."""
    log = read_ulog(path)
    fig = logs.log_figures(log)
    sp_times = log.topic("vehicle_local_position_setpoint")["timestamp"] / 1e6
    want = report.record_log_figures(record, times_s=sp_times, float32=True)
    assert fig.samples == want.samples > 0
    assert fig.rms_m == pytest.approx(want.rms_m, rel=1e-9, abs=1e-12)
    assert fig.max_error_m == pytest.approx(want.max_error_m, rel=1e-9)
    assert [m[0] for m in fig.modes] == [m[0] for m in want.modes]
    assert [m[1] for m in fig.modes] == pytest.approx([m[1] for m in want.modes], abs=1e-9)
    assert fig.duration_s == pytest.approx(want.duration_s, abs=0.0021)  # the controller may log one step more
    assert fig.failsafes == []
    return fig


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """A short spiral mission flown stepped on the EKF, with a parameter set before it: (folder, record)."""
    folder = tmp_path_factory.mktemp("ulog-flight")
    mission = spiral_mission(SpiralMissionSpec(radius=2.0, period=12.0, advance=0.5, turns=0.5, samples_per_turn=8))
    with Vehicle(mission, estimator="ekf", sensors=True, artifacts=folder) as v:
        assert v.gcs.param_set("MPC_XY_CRUISE", 4.0) is not None
        v.upload_mission()
        v.start_mission()
        v.run_until(landed, 120, check_every=1.0)
        v.run_for(0.5)
        record = v.record()
    return folder, record


def test_the_log_of_a_flight_reads_whole_in_pxs_tools_and_holds_what_they_plot(flight, tmp_path):
    folder, record = flight
    u = check_log(folder / "flight.ulg", record, tmp_path)
    assert [(n, round(v, 3)) for _, n, v in u.changed_parameters] == [("MPC_XY_CRUISE", 4.0)]
    texts = [m.message for m in u.logged_messages]
    assert "armed" in texts and any(t.startswith("reached item") for t in texts) and "touchdown" in texts
    gps = u.get_dataset("vehicle_gps_position").data
    assert gps["time_utc_usec"][0] // 10**6 == 1735732800 + gps["timestamp_sample"][0] // 10**6  # UTC_START + t


def test_vtol_sitl_log_says_what_the_record_says(flight, capsys):
    folder, record = flight
    fig = check_figures(folder / "flight.ulg", record)
    assert [m[0] for m in fig.modes] == ["AUTO_LOITER", "AUTO_MISSION", "AUTO_LOITER"]  # on the ground: Hold
    assert logs.main([str(folder / "flight.ulg")]) == 0
    out = capsys.readouterr().out
    assert "PX4 v1.15.4" in out and "AUTO_MISSION" in out and "failsafes: none" in out
    assert f"{fig.rms_m[0]:.4f}" in out
    assert logs.main([str(folder / "flight.ulg"), "--json", "-"]) == 0
    assert json.loads(capsys.readouterr().out)["samples"] == fig.samples


def test_the_topics_and_fields_the_page_lists_are_all_checked():
    doc = documented()
    assert set(doc) == set(BY_NAME)  # every topic logged is on the page
    assert {"nav_state", "failsafe", "gcs_connection_lost"} <= doc["vehicle_status"]
    assert {"eph", "evv", "dead_reckoning", "delta_vxy[1]", "xy_reset_counter"} <= doc["vehicle_local_position"]
    assert {"lat_lon_reset_counter", "delta_alt"} <= doc["vehicle_global_position"]
    assert {"control_mode_flags", "hdg_test_ratio", "time_slip"} <= doc["estimator_status"]
    assert {"eso_accel_ned[2]", "torque_max_nm"} <= doc["vtol_disturbance"] | doc["vtol_control_law"]


def test_vtol_sitl_log_of_a_file_that_is_no_log_is_one_line(tmp_path):
    bad = tmp_path / "x.ulg"
    bad.write_text("hello")
    r = subprocess.run([sys.executable, "-m", "sitl.cli", "log", str(bad)], capture_output=True, text=True,
                       env=child_env(), timeout=120)
    assert r.returncode == 2 and r.stderr.strip() == f"vtol-sitl: error: {bad}: not a ULog file (no ULog header)"


@pytest.mark.slow
@pytest.mark.parametrize("mission", MISSIONS, ids=lambda p: p.name)
def test_every_shipped_mission_flown_by_fly_leaves_a_log_pxs_tools_read(tmp_path, mission):
    res = fly_mission(mission, tmp_path / "out", progress=False, plots=False, log=lambda *a: None)
    assert res.landed
    rec = read_record(tmp_path / "out" / "record.parquet")
    check_log(tmp_path / "out" / "flight.ulg", rec, tmp_path)
    fig = check_figures(tmp_path / "out" / "flight.ulg", rec)
    assert fig.rms_m == pytest.approx(res.rms_m, rel=0.2)  # the 10 Hz samples of the 500 Hz error


@pytest.mark.slow
def test_a_log_at_full_rate_gives_the_records_tracking_error(tmp_path):
    mission = MISSIONS[[p.name for p in MISSIONS].index("spiral-short.waypoints")]
    res = fly_mission(mission, tmp_path / "out", progress=False, plots=False, log=lambda *a: None, ulog_full_rate=True)
    fig = logs.log_figures(read_ulog(tmp_path / "out" / "flight.ulg"))
    assert fig.samples == res.samples
    assert fig.rms_m == pytest.approx(res.rms_m, rel=1e-4)  # float32 positions of a 500 Hz error
    assert fig.max_error_m == pytest.approx(res.max_error_m, rel=1e-4)


def _flight_script(v: Vehicle) -> None:
    v.gcs.arm(check=True)
    v.run_for(0.3)
    v.gcs.takeoff(3.0, check=True)
    v.run_for(4.0)


@pytest.mark.slow
def test_the_same_seed_gives_the_same_log_bytes(tmp_path):
    blobs = []
    for k in range(2):
        with Vehicle(estimator="ekf", sensors=True, wind="light", seed=3, artifacts=tmp_path / f"v{k}") as v:
            _flight_script(v)
            v.gcs.land(check=True)
            v.run_until(landed, 60)
        blobs.append((tmp_path / f"v{k}" / "flight.ulg").read_bytes())
    assert len(blobs[0]) > 100_000 and blobs[0] == blobs[1]


@pytest.mark.slow
def test_a_controller_killed_mid_flight_leaves_a_log_read_up_to_its_last_records(tmp_path):
    with Vehicle(estimator="ekf", sensors=True, artifacts=tmp_path, speed=0.0) as v:
        v.gcs.arm(check=True)
        v.gcs.takeoff(5.0, check=True)
        v.run_for(3.0)  # free-running: the clock goes on meanwhile
        (ctl,) = [p for p in v._stack.processes if p.name == "controller"]
        ctl.signal(signal.SIGKILL)
        ctl.proc.wait(10)
        t_kill = v.state.t
        size = v.ulog.stat().st_size
        u = pyulog.ULog(str(v.ulog))
        assert not u.file_corruption
        pos = u.get_dataset("vehicle_local_position_groundtruth").data
        assert -pos["z"].min() > 0.5  # it was flying
        assert u.last_timestamp / 1e6 > t_kill - 1.0  # up to its last tenth of a second (and the wait)
        assert v.ulog.stat().st_size == size  # nothing after the kill
