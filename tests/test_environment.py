"""sitl.runtime.environment: ``python -m sitl --sensors --wind ...`` with ``python -m controller --estimator ekf``,
as real processes; the options and their errors."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import pytest

from controller.estimation.ekf import Ekf
from controller.scenario import load_scenario, make_controller, make_trajectory
from controller.transport.bus import Topology
from sitl.physics.wind import WindParams
from sitl.physics.world import World
from sitl.runtime.environment import add_environment_arguments, environment_from_args
from sitl.runtime.inprocess import fly
from sitl.physics.factory import build_plant
from sitl.runtime.recorder import write_flightlog_csv
from sitl.sensors.suite import SensorConfig

ROOT = Path(__file__).resolve().parents[1]
SC = load_scenario("paper")


def _args(*argv):
    p = argparse.ArgumentParser()
    add_environment_arguments(p)
    return p.parse_args(list(argv))


def test_nothing_asked_nothing_changed():
    env = environment_from_args(_args())
    plant = build_plant(SC, **env.plant_options)
    assert env.world(plant) is plant and env.sensors is None and env.wind is None


def test_options_become_the_environment():
    env = environment_from_args(_args("--sensors", "--sensor-param", "gps.rate_hz=5", "--sensor-param",
                                      "mag.noise_sigma=0.01,0.01,0.02", "--gps-outage", "10,5", "--wind", "light",
                                      "--wind-mean", "1,2,0", "--gust", "3,0.5,1,0,4,0", "--seed", "7",
                                      "--home", "46.5,7.0,1000"))
    assert env.sensors.gps.rate_hz == 5.0 and env.sensors.gps.outages == ((10.0, 5.0),)
    assert env.sensors.mag.noise_sigma == (0.01, 0.01, 0.02) and env.sensors.home_alt == 1000.0
    assert env.wind == WindParams(mean_ned=(1.0, 2.0, 0.0), turbulence="light", gusts=env.wind.gusts)
    assert env.wind.gusts[0].amplitude_ned == (0.0, 4.0, 0.0) and env.seed == 7
    w = env.world(build_plant(SC, **env.plant_options))
    assert isinstance(w, World)


@pytest.mark.parametrize("argv,text", [
    (("--sensors", "--sensor-param", "imu.gyro.noise_density=nan"), "GyroParams.noise_density"),
    (("--sensors", "--sensor-param", "imu.gyro.noise_density=-1"), "GyroParams.noise_density"),
    (("--sensors", "--sensor-param", "gps.rate=5"), "no field 'rate'"),
    (("--sensors", "--sensor-param", "baro.noise_sigma"), "NAME=VALUE"),
    (("--gps-outage", "1,2"), "need --sensors"),
    (("--sensors", "--gps-outage", "1"), "--gps-outage"),
    (("--gust", "1,2,3"), "--gust"),
    (("--seed", "-1"), "--seed"),
    (("--sensors", "--home", "95,0,0"), "home_lat"),
])
def test_bad_options_are_refused_by_name(argv, text):
    with pytest.raises(ValueError, match=text):
        environment_from_args(_args(*argv))


def test_the_simulator_refuses_bad_sensor_parameters_with_one_line():
    r = subprocess.run([sys.executable, "-m", "sitl", "--sensors", "--sensor-param", "gps.noise_h=-0.2",
                        "--duration", "0.1"], cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "GpsParams.noise_h" in r.stderr and "Traceback" not in r.stderr


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def test_two_processes_with_sensors_wind_and_the_ekf_equal_the_inprocess_run(tmp_path):
    """Sensors, turbulence and the EKF over zenoh give the in-process run bit for bit (same seed)."""
    duration, seed = 4.0, 5
    wind = WindParams(turbulence="moderate", mean_ned=(2.0, 0.0, 0.0))
    world = World(build_plant(SC, wind=wind), sensors=SensorConfig(), wind=wind, seed=seed)
    log = fly(world, make_controller(SC, "wang_su_repaired", 1), make_trajectory(SC), duration, SC.control_dt,
              estimator=Ekf())
    write_flightlog_csv(log, tmp_path / "inprocess.csv")
    topo = Topology.free()
    rec = tmp_path / "lockstep.csv"
    sim = ctl = None
    try:
        sim = subprocess.Popen([sys.executable, "-m", "sitl", "--scenario", "paper", "--speed", "0", "--duration",
                                str(duration), "--record", str(rec), "--sensors", "--wind", "moderate",
                                "--wind-mean", "2,0,0", "--seed", str(seed), *topo.args("sim")],
                               cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        ctl = subprocess.Popen([sys.executable, "-m", "controller", "--scenario", "paper", "--nominal-index", "1",
                                "--estimator", "ekf", *topo.args("controller")],
                               cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        assert sim.wait(timeout=180) == 0, sim.stderr.read()
    finally:
        for p in (sim, ctl):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait(timeout=10)
    assert rec.read_bytes() == (tmp_path / "inprocess.csv").read_bytes()


def test_a_controller_on_the_ekf_says_why_it_cannot_fly_without_sensors(tmp_path):
    topo = Topology.free()
    sim = ctl = None
    try:
        sim = subprocess.Popen([sys.executable, "-m", "sitl", "--scenario", "paper", "--speed", "0", "--duration",
                                "1", "--reply-timeout", "0.2", *topo.args("sim")], cwd=ROOT, env=_env(),
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        ctl = subprocess.Popen([sys.executable, "-m", "controller", "--scenario", "paper", "--estimator", "ekf",
                                *topo.args("controller")], cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True)
        lines = []
        for line in ctl.stderr:
            lines.append(line)
            if "needs sensor samples" in line:
                break
        assert any("--sensors" in line for line in lines), lines
        assert sim.poll() is None  # the simulator holds the vehicle, it does not run on
    finally:
        for p in (sim, ctl):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait(timeout=10)


def test_up_and_fly_default_to_the_ekf_on_sensors():
    from sitl.runtime.launcher import LaunchError, build_parser, flight_environment_args

    args = build_parser().parse_args([])
    assert (args.estimator, args.no_sensors, args.wind, args.seed) == ("ekf", False, "none", 0)
    assert flight_environment_args() == (["--sensors", "--seed", "0"], ["--estimator", "ekf"])
    assert flight_environment_args("truth", False) == ([], ["--estimator", "truth"])
    assert flight_environment_args("ekf", True, "moderate", 4) == (["--sensors", "--wind", "moderate", "--seed", "4"],
                                                                  ["--estimator", "ekf"])
    with pytest.raises(LaunchError, match="--no-sensors"):
        flight_environment_args("ekf", False)
    from sitl.fly import build_parser as fly_parser

    f = fly_parser().parse_args(["m.plan", "--wind", "severe", "--estimator", "truth", "--no-sensors"])
    assert (f.estimator, f.no_sensors, f.wind) == ("truth", True, "severe")
