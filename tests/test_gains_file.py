"""controller.gains_file and its users: a gains file is read and checked (one line naming the file and the
field), applied over a scenario's gains, and taken by ``python -m controller``, ``sitl.api.Vehicle``,
``vtol-sitl fly``/``up``/``campaign``/``paper`` as ``--gains FILE`` / ``gains=``."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from controller.gains_file import GainsFileError, apply_gains, check_gains, format_gains_file, read_gains_file, \
    write_gains_file
from controller.laws.wang_su import WangSuGains
from controller.scenario import load_scenario, make_controller

ROOT = Path(__file__).resolve().parents[1]
TUNED = {"wang_su_repaired": {"w0_z": 25.0, "k2": 4.5}}


def _file(tmp_path, text: str) -> Path:
    p = tmp_path / "gains.toml"
    p.write_text(text)
    return p


def test_written_file_reads_back_and_applies(tmp_path):
    p = write_gains_file(tmp_path / "g.toml", TUNED, "a header\nsecond line", {"wang_su_repaired": WangSuGains})
    text = p.read_text()
    assert text.startswith("# a header\n# second line\n") and "rad/s, translational ESO bandwidth, z (WS_W0_Z)" in text
    assert read_gains_file(p) == TUNED
    sc = apply_gains(load_scenario("paper"), read_gains_file(p), str(p))
    g = make_controller(sc, "wang_su_repaired", 0).gains
    assert (g.w0_z, g.k2, g.w0_xy) == (25.0, 4.5, 10.0)  # the rest: the scenario's
    assert make_controller(sc, "wang_su_paper", 0).gains.w0_z == 10.0  # another controller keeps its own
    assert make_controller(load_scenario("paper"), "wang_su_repaired", 0).gains.w0_z == 10.0  # not changed in place


@pytest.mark.parametrize("text,msg", [
    ("[wang_su_repaired]\nw0_z = 'a'\n", "wang_su_repaired.w0_z: expected a finite number"),
    ("[wang_su_repaired]\nw0_z = nan\n", "wang_su_repaired.w0_z: expected a finite number"),
    ("w0_z = 3.0\n", "w0_z: a table of gains per controller"),
    ("", "no controller table"),
    ("[wang_su_repaired\n", "not TOML"),
])
def test_bad_layout_is_one_line(tmp_path, text, msg):
    p = _file(tmp_path, text)
    with pytest.raises(GainsFileError) as e:
        read_gains_file(p)
    assert str(e.value).startswith(f"{p}: ") and msg in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("gains,msg", [
    ({"wang_su_tuned": {"k2": 1.0}}, "wang_su_tuned: not a controller here"),
    ({"wang_su_repaired": {"k9": 1.0}}, "wang_su_repaired.k9: not a field of WangSuGains"),
    ({"wang_su_repaired": {"w0_z": 500.0}}, "wang_su_repaired.w0_z: 500 outside its declared bounds [0.5, 200] rad/s"),
    ({"se3": {"kx": -1.0}}, "se3.kx: -1 outside its declared bounds"),
])
def test_bad_names_and_bounds_are_one_line(gains, msg):
    with pytest.raises(GainsFileError, match=msg.replace("[", r"\[").replace("]", r"\]")):
        check_gains(load_scenario("paper"), gains, "f.toml")


def test_format_without_classes_still_reads():
    assert "[se3]\nkx = 12.0\n" in format_gains_file({"se3": {"kx": 12.0}})


def test_controller_process_refuses_a_bad_gains_file(tmp_path):
    p = _file(tmp_path, "[wang_su_repaired]\nw0_z = 900.0\n")
    r = subprocess.run([sys.executable, "-m", "controller", "--gains", str(p)], capture_output=True, text=True,
                       timeout=300, cwd=ROOT)
    assert r.returncode == 2
    assert r.stderr.strip() == f"python -m controller: error: {p}: wang_su_repaired.w0_z: 900 outside its declared " \
                               "bounds [0.5, 200] rad/s"


def test_vehicle_refuses_a_bad_gains_file_before_starting(tmp_path):
    from sitl.api import Vehicle, VehicleError

    p = _file(tmp_path, "[wang_su_repaired]\nk9 = 1.0\n")
    with pytest.raises(VehicleError, match=r"--gains .*wang_su_repaired.k9: not a field of WangSuGains"):
        Vehicle(gains=p)


@pytest.mark.slow
def test_fly_and_up_refuse_a_bad_gains_file_before_starting(tmp_path):
    p = _file(tmp_path, "[wang_su_repaired]\nk9 = 1.0\n")
    for cmd in (["fly", str(ROOT / "missions" / "spiral-short.waypoints")], ["up"]):
        r = subprocess.run([sys.executable, "-m", "sitl.cli", *cmd, "--gains", str(p)], capture_output=True,
                           text=True, timeout=300, cwd=ROOT)
        assert r.returncode == 2, r.stderr
        assert r.stderr.strip().splitlines()[-1].startswith("vtol-sitl: error: --gains ") and "k9" in r.stderr


@pytest.mark.slow
def test_vehicle_flies_the_gains_of_the_file(tmp_path):
    """The controller process serves the file's gains as its parameters (PX4's PARAM_VALUE over MAVLink)."""
    from sitl.api import Vehicle

    p = write_gains_file(tmp_path / "g.toml", TUNED)
    with Vehicle(gains=p, mavsdk=False) as v:
        got = v.gcs.param_get("WS_W0_Z")
        assert got is not None and got.param_value == pytest.approx(25.0)
        assert v.gcs.param_get("WS_W0_XY").param_value == pytest.approx(10.0)
    with Vehicle(mavsdk=False) as v:
        assert v.gcs.param_get("WS_W0_Z").param_value == pytest.approx(10.0)


def test_campaign_takes_a_gains_file_and_a_preset_of_one(tmp_path):
    from sitl.campaign.spec import SpecError, load_spec
    from sitl.campaign.task import make_tasks
    from controller.scenario import scenario_from_dict

    g = write_gains_file(tmp_path / "tuned.toml", TUNED)
    spec = tmp_path / "c.toml"
    spec.write_text('cases = 2\nduration = 1.0\nrms_window_start = 0.5\ncontrollers = ["wang_su_repaired", '
                    '{ name = "wang_su_tuned", from = "wang_su_repaired", gains = "tuned.toml" }]\n')
    s = load_spec(spec)
    t = {x["controller"]: x for x in make_tasks(s)[:2]}
    gains = lambda task: make_controller(scenario_from_dict(task["doc"]), task["controller"], 0).gains  # noqa: E731
    assert gains(t["wang_su_tuned"]).w0_z == 25.0 and gains(t["wang_su_repaired"]).w0_z == 10.0
    s2 = load_spec(spec, gains=g)  # --gains: over the controller it names
    t2 = {x["controller"]: x for x in make_tasks(s2)[:2]}
    assert gains(t2["wang_su_repaired"]).w0_z == 25.0
    assert t2["wang_su_repaired"]["key"] != t["wang_su_repaired"]["key"]  # another row, not a stale one
    bad = write_gains_file(tmp_path / "bad.toml", {"se3": {"kx": 3.0}})
    with pytest.raises(SpecError, match=r"--gains: .*bad.toml: se3: not a controller here"):
        load_spec(spec, gains=bad)


@pytest.mark.slow
def test_paper_takes_a_gains_file(tmp_path):
    g = write_gains_file(tmp_path / "g.toml", TUNED)
    base = [sys.executable, "-m", "sitl.cli", "paper", "--duration", "1", "--ratios", "0.9", "--controllers",
            "wang_su_repaired", "--no-out", "--jobs", "1"]
    a = subprocess.run(base + ["--json", str(tmp_path / "a.json")], capture_output=True, text=True, cwd=ROOT,
                       timeout=300)
    b = subprocess.run(base + ["--json", str(tmp_path / "b.json"), "--gains", str(g)], capture_output=True,
                       text=True, cwd=ROOT, timeout=300)
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    ja, jb = (json.loads((tmp_path / f).read_text()) for f in ("a.json", "b.json"))
    assert ja["gains"]["wang_su_repaired"]["w0_z"] == 10.0 and jb["gains"]["wang_su_repaired"]["w0_z"] == 25.0
    assert ja["controllers"] != jb["controllers"]
