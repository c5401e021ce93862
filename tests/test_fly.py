"""sitl.fly: `vtol-sitl fly MISSION` flies each shipped mission over MAVLink and reports the tracking error."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import all as M

from controller.model.enums import Mode
from controller.transport import wire
from link.mission.item import Item
from link.mission_files import DEFAULT_HOME, Mission, read_mission, write_mission
from sitl.fly import Progress, estimate_duration
from sitl.report import FLIGHT_COLUMNS, error_summary, join_flight, tracking_error

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ROOT / "missions"
#: The flight core's accuracy on a mission: RMS per axis and largest error (m), no disturbance, on the true state.
RMS_LIMIT_M = 0.05
MAX_ERROR_LIMIT_M = 0.15
#: ...and flown on the EKF with PX4's sensor noise in moderate Dryden turbulence (issue 14).
RMS_LIMIT_EKF_M = 0.3
MAX_ERROR_LIMIT_EKF_M = 1.0


def run_cli(*args, timeout=900):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "sitl.cli", *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=timeout)


# --------------------------------------------------------------------------- no processes
def test_missing_mission_is_one_line():
    r = run_cli("fly", "missions/no-such.waypoints", "--output", "/tmp/never-written")
    assert r.returncode == 2
    assert r.stderr.strip() == "vtol-sitl: error: missions/no-such.waypoints: no such mission file"


def test_unflyable_mission_is_refused_before_anything_starts(tmp_path):
    m = Mission(DEFAULT_HOME, (Item(M.MAV_CMD_NAV_TAKEOFF, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, (0, 0, 0, 0),
                                    DEFAULT_HOME.lat, DEFAULT_HOME.lon, 5.0),
                               Item(M.MAV_CMD_DO_JUMP, M.MAV_FRAME_MISSION, (1, 2, 0, 0))))
    path = write_mission(m, tmp_path / "jump.plan")
    r = run_cli("fly", str(path), "--output", str(tmp_path / "out"))
    assert r.returncode == 2
    assert r.stderr.strip() == "vtol-sitl: error: item 1: MAV_CMD_DO_JUMP is not a command this vehicle flies"
    assert not (tmp_path / "out").exists()


def test_json_folder_is_created_like_the_output_folder(tmp_path):
    # as in the README's main job on a clean clone, where out/ does not exist yet
    summary = tmp_path / "new" / "deeper" / "s.json"
    r = run_cli("fly", "missions/spiral-short.waypoints", "--no-plots", "--no-progress",
                "--output", str(tmp_path / "out"), "--json", str(summary))
    assert r.returncode == 0, r.stderr[-2000:]
    assert json.loads(summary.read_text())["items_reached"] == 19


def test_estimate_duration_of_the_paper_spiral():
    est = estimate_duration(read_mission(MISSIONS / "paper-spiral.waypoints"))
    assert 100.0 < est < 130.0  # 100 s of spiral plus takeoff and landing


def test_progress_bar_lines_when_not_a_tty():
    buf = io.StringIO()
    bar = Progress(10.0, 5, stream=buf)
    for k in range(12):
        bar.update(float(k), min(k // 2, 5))
    bar.update(11.0, 5, final=True)
    lines = buf.getvalue().splitlines()
    assert 5 <= len(lines) <= 12
    assert lines[-1].startswith("[" + "#" * 30 + "]") and "item 5/5" in lines[-1]


def test_join_flight_pairs_status_with_the_recorded_step(tmp_path):
    """Rows are matched by step number; the error is position minus the reference of that step."""
    from sitl.runtime.server import RECORD_HEADER

    rec = tmp_path / "rec.csv"
    rows = []
    for seq in range(30):
        t = seq * 0.002
        x = np.zeros(16)
        x[0:3] = (seq * 0.1, -seq * 0.2, -1.0)
        rows.append(f"{seq},{t!r}," + ",".join(map(repr, x.tolist())) + ",39.2,0.0,0.0,0.0\n")
    rec.write_text(RECORD_HEADER + "".join(rows))
    payloads = []
    for seq in range(0, 30, 10):
        ref = np.zeros(18)
        ref[0:3] = (seq * 0.1 - 0.05, -seq * 0.2, -1.5)
        payloads.append(wire.StatusMsg(seq, seq * 0.002, Mode.MISSION, True, 1, 3, -1, ref,
                                       np.array([0.1, 0.2, 0.3]), np.zeros(3), 39.2, np.zeros(3)).encode())
    payloads.append(b"garbage")
    table = join_flight(rec, payloads)
    assert list(table) == FLIGHT_COLUMNS
    assert list(table["seq"]) == [0, 10, 20]
    err, mask = tracking_error(table)
    assert mask.all()
    assert np.allclose(err, [[0.05, 0.0, 0.5]] * 3)
    rms, largest, samples = error_summary(table)
    assert np.allclose(rms, [0.05, 0.0, 0.5]) and np.isclose(largest, np.hypot(0.05, 0.5)) and samples == 3
    assert np.allclose(table["eso_acc_d"], 0.3)


# --------------------------------------------------------------------------- real flights
def _check_outputs(out: Path, summary: dict, mission: Path, rms_limit: float = RMS_LIMIT_M,
                   max_limit: float = MAX_ERROR_LIMIT_M, also: set = frozenset()) -> None:
    n_items = len(read_mission(mission).items)
    assert summary["items"] == n_items
    assert summary["items_reached"] == n_items
    assert summary["landed"] is True
    assert len(summary["rms_m"]) == 3
    assert all(0.0 < v < rms_limit for v in summary["rms_m"]), summary
    assert 0.0 < summary["max_error_m"] < max_limit, summary
    assert summary["sim_s"] > 10 and summary["wall_s"] > 0
    assert summary["realtime_factor"] == pytest.approx(summary["sim_s"] / summary["wall_s"])
    for name in ("flight.csv", "gcs.tlog", "vehicle.tlog", "path.png", "errors.png", "eso.png", "summary.json"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    header = (out / "flight.csv").read_text().splitlines()[0].split(",")
    assert header == FLIGHT_COLUMNS
    # both tlogs read with pymavlink's log reader, and hold the upload and the flight
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    for tlog in ("gcs.tlog", "vehicle.tlog"):
        log = mavutil.mavlink_connection(str(out / tlog), dialect="all")
        types = set()
        while True:
            m = log.recv_match()
            if m is None:
                break
            types.add(m.get_type())
        assert {"MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ACK", "COMMAND_ACK", "MISSION_ITEM_REACHED",
                "LOCAL_POSITION_NED", "HEARTBEAT"} | set(also) <= types, (tlog, types)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["spiral-short.waypoints", "paper-spiral.waypoints", "spiral-wide.plan"])
@pytest.mark.parametrize("environment", ["truth", "ekf-moderate"])
def test_fly_shipped_mission_lands_within_accuracy(tmp_path, name, environment):
    out = tmp_path / "out"
    js = tmp_path / "summary.json"
    # on the true state (the flight core's own accuracy), and on the EKF (fly's default) in moderate turbulence
    extra = ["--estimator", "truth", "--no-sensors"] if environment == "truth" else ["--wind", "moderate"]
    r = run_cli("fly", f"missions/{name}", "--output", str(out), "--json", str(js), "--no-progress", *extra)
    assert r.returncode == 0, r.stdout + r.stderr
    summary = json.loads(js.read_text())
    assert set(summary) >= {"mission", "items", "items_reached", "landed", "rms_m", "max_error_m", "sim_s",
                            "wall_s", "realtime_factor", "estimator", "wind", "seed"}
    assert summary["mission"] == f"missions/{name}"
    assert summary["estimator"] == ("truth" if environment == "truth" else "ekf")
    assert "landed" in r.stdout and "RMS tracking error" in r.stdout
    if environment == "truth":
        _check_outputs(out, summary, MISSIONS / name)
    else:
        _check_outputs(out, summary, MISSIONS / name, RMS_LIMIT_EKF_M, MAX_ERROR_LIMIT_EKF_M,
                       {"HIGHRES_IMU", "SCALED_IMU", "SCALED_PRESSURE", "ESTIMATOR_STATUS", "WIND_COV"})
    assert json.loads((out / "summary.json").read_text()) == summary
    print(name, summary)
