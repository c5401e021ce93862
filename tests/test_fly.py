"""sitl.fly: `vtol-sitl fly MISSION` flies each shipped mission over MAVLink and reports the tracking error."""

from __future__ import annotations

import contextlib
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
from controller.transport.record import CONTROL_COLUMNS, read_record
from link.mission.item import Item
from link.mission.files import DEFAULT_HOME, Mission, read_mission, write_mission
from sitl.fly import WALL_KEYS, Progress, estimate_duration
from sitl.report import (FLIGHT_COLUMNS, RECORD_COLUMNS, error_summary, flight_figures, flight_table, join_records,
                         record_digest, tracking_error)
from sitl.runtime.recorder import RECORD_COLUMNS as SIM_COLUMNS

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ROOT / "missions"
#: The flight core's accuracy on a mission: RMS per axis and largest error (m), no disturbance, on the true state.
RMS_LIMIT_M = 0.05
MAX_ERROR_LIMIT_M = 0.15
#: ...and flown on the EKF with PX4's sensor noise in moderate Dryden turbulence.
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
                               Item(M.MAV_CMD_DO_SET_SERVO, M.MAV_FRAME_MISSION, (1, 1500, 0, 0))))
    path = write_mission(m, tmp_path / "servo.plan")
    r = run_cli("fly", str(path), "--output", str(tmp_path / "out"))
    assert r.returncode == 2
    assert r.stderr.strip() == "vtol-sitl: error: item 1: MAV_CMD_DO_SET_SERVO is not a command this vehicle flies"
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


def _records(n=30):
    sim = {c: np.zeros(n) for c in SIM_COLUMNS}
    sim["seq"] = np.arange(n)
    sim["t"] = np.arange(n) * 0.002
    sim["x0"], sim["x1"], sim["x2"] = np.arange(n) * 0.1, -np.arange(n) * 0.2, np.full(n, -1.0)
    sim["thrust_d"] = np.full(n, 39.2)
    ctl = {c: np.zeros(n) for c in CONTROL_COLUMNS}
    ctl["seq"], ctl["t"] = sim["seq"].copy(), sim["t"].copy()
    ctl["mode"], ctl["armed"], ctl["mission_id"] = np.full(n, int(Mode.MISSION)), np.ones(n), np.ones(n)
    ctl["mission_reached"] = np.minimum(np.arange(n) // 10, 2)
    ctl["ref_n"], ctl["ref_e"], ctl["ref_d"] = sim["x0"] - 0.05, sim["x1"], np.full(n, -1.5)
    ctl["eso_acc_d"] = np.full(n, 0.3)
    return sim, ctl


def test_join_records_pairs_the_steps_and_every_figure_comes_from_them():
    """Rows are matched by step number; the error is position minus the reference of that step."""
    sim, ctl = _records()
    ctl = {k: v[5:] for k, v in ctl.items()}  # the controller recorded from step 5 on
    rec = join_records(sim, ctl)
    assert list(rec) == RECORD_COLUMNS
    assert list(rec["seq"]) == list(range(5, 30))
    table = flight_table(rec)
    assert list(table) == FLIGHT_COLUMNS
    err, mask = tracking_error(table)
    assert mask.all() and np.allclose(err, [[0.05, 0.0, 0.5]] * 25)
    rms, largest, samples = error_summary(table)
    assert np.allclose(rms, [0.05, 0.0, 0.5]) and np.isclose(largest, np.hypot(0.05, 0.5)) and samples == 25
    fig = flight_figures(rec, n_items=3)
    assert fig.items_reached == 3 and fig.samples == 25 and fig.steps == 25
    assert fig.sim_s == pytest.approx(24 * 0.002)  # never disarmed: to the last step
    assert not fig.landed  # still in the air at the end


def test_digest_is_of_the_numbers_not_the_file():
    sim, ctl = _records()
    rec = join_records(sim, ctl)
    d = record_digest(rec)
    assert d.startswith("sha256:") and d == record_digest({k: v.copy() for k, v in rec.items()})
    as_floats = {k: v.astype(float) for k, v in rec.items()}  # as a CSV reads back
    assert record_digest(as_floats) == d
    rec["pos_n"] = rec["pos_n"].copy()
    rec["pos_n"][7] = np.nextafter(rec["pos_n"][7], 1.0)  # one bit of one number
    assert record_digest(rec) != d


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
    for name in ("record.parquet", "gcs.tlog", "vehicle.tlog", "path.png", "errors.png", "eso.png", "summary.json"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    rec = read_record(out / "record.parquet")
    assert list(rec) == RECORD_COLUMNS and len(rec["t"]) == summary["steps"]
    assert np.array_equal(rec["seq"], np.arange(len(rec["seq"])))  # every control period, from step 0
    assert record_digest(rec) == summary["digest"]
    assert not list(out.glob("logs/*record*"))  # the processes' records are in the flight's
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


def _tlog(path):
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(path), dialect="all")
    while (m := log.recv_match()) is not None:
        yield m


@pytest.mark.slow
def test_fly_the_qgroundcontrol_survey_with_its_fence_and_rally_points(tmp_path):
    """QGC's survey plan (camera trigger distance, gimbal, a survey ComplexItem, fence, rally points) flies to landed."""
    out = tmp_path / "out"
    r = run_cli("fly", "missions/qgc-survey.plan", "--output", str(out), "--no-plots", "--no-progress")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "uploaded 17 items, 6 fence items, 2 rally points" in r.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["landed"] and summary["items_reached"] == summary["items"] == 17
    acks, counts, texts, chunks = [], [], [], {}
    for m in _tlog(out / "gcs.tlog"):
        t = m.get_type()
        if t == "MISSION_ACK" and m.get_srcSystem() == 1:
            acks.append((m.mission_type, m.type))
        elif t == "MISSION_COUNT" and m.get_srcSystem() == 255:
            counts.append((m.mission_type, m.count))
        elif t == "STATUSTEXT":
            parts = chunks.setdefault(m.id, []) if m.id else []
            parts.append(m.text)
            if len(m.text) < 50 or not m.id:
                texts.append("".join(parts))
                chunks.pop(m.id, None)
    assert counts == [(M.MAV_MISSION_TYPE_FENCE, 6), (M.MAV_MISSION_TYPE_RALLY, 2), (M.MAV_MISSION_TYPE_MISSION, 17)]
    assert acks == [(M.MAV_MISSION_TYPE_FENCE, 0), (M.MAV_MISSION_TYPE_RALLY, 0), (M.MAV_MISSION_TYPE_MISSION, 0)]
    ignored = [t for t in texts if "payload items ignored" in t]
    assert ignored == ["9 payload items ignored: DO_GIMBAL_MANAGER_PITCHYAW, SET_CAMERA_MODE, DO_SET_CAM_TRIGG_DIST x4, "
                       "DO_MOUNT_CONTROL, DO_SET_ROI_NONE, IMAGE_STOP_CAPTURE"]  # once, for the one upload
    assert "geofence: 2 zones" in texts and "2 rally points" in texts


@pytest.mark.slow
def test_two_flights_are_the_same_bit_for_bit_whatever_the_format(tmp_path):
    """The same mission twice (once with a CSV record): the same summary and digest, wall figures aside."""
    runs = []
    for k, fmt in enumerate(("parquet", "csv")):
        js = tmp_path / f"s{k}.json"
        r = run_cli("fly", "missions/spiral-short.waypoints", "--output", str(tmp_path / "out"), "--json", str(js),
                    "--no-progress", "--no-plots", "--record-format", fmt)
        assert r.returncode == 0, r.stdout + r.stderr
        runs.append(json.loads(js.read_text()))
    assert runs[1]["record"] == "record.csv" and (tmp_path / "out" / "record.csv").stat().st_size > 0
    same = [{k: v for k, v in s.items() if k not in WALL_KEYS + ("record",)} for s in runs]
    assert same[0] == same[1]
    assert runs[0]["digest"].startswith("sha256:") and runs[0]["landed"] and runs[0]["items_reached"] == 19


@contextlib.contextmanager
def _busy_cores(n: int = 2):
    """A busy loop on each of ``n`` cores for the duration (the CPU load the determinism must survive)."""
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]
    try:
        yield
    finally:
        for p in procs:
            p.kill()
            p.wait()


SHIPPED = sorted(p.name for p in MISSIONS.iterdir() if p.suffix in (".plan", ".waypoints"))


@pytest.mark.slow
@pytest.mark.parametrize("stem", sorted({Path(n).stem for n in SHIPPED}))
def test_each_shipped_mission_flies_the_same_to_the_bit_with_both_cores_busy(tmp_path, stem):
    """fly's default (the EKF on the sensors): quiet, then under a busy loop on both cores; the same --json.

    A mission shipped as both ``.waypoints`` and ``.plan`` is flown once from each (the two files hold
    the same items), so every shipped file is flown and compared.
    """
    files = [n for n in SHIPPED if Path(n).stem == stem]
    files = files if len(files) == 2 else files * 2
    runs = []
    for k, name in enumerate(files):
        js = tmp_path / f"s{k}.json"
        with _busy_cores() if k == 1 else contextlib.nullcontext():
            r = run_cli("fly", f"missions/{name}", "--output", str(tmp_path / f"out{k}"), "--json", str(js),
                        "--no-progress", "--no-plots")
        assert r.returncode == 0, r.stdout + r.stderr
        runs.append(json.loads(js.read_text()))
    same = [{k: v for k, v in s.items() if k not in WALL_KEYS + ("mission", "output")} for s in runs]
    assert same[0] == same[1], (files, same)
    assert runs[0]["landed"] and runs[0]["estimator"] == "ekf" and runs[0]["digest"].startswith("sha256:")
    print(stem, files, runs[0]["digest"], "wall", [round(s["wall_s"], 1) for s in runs])
