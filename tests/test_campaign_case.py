"""sitl.campaign.case: each input changes what it says, on the plant or on the nominal model."""

from __future__ import annotations

import math
import tomllib
from importlib import resources

import numpy as np
import pytest

from controller.math.mrp import to_euler
from controller.scenario import load_scenario, make_controller, make_trajectory, scenario_from_dict
from sitl.campaign.case import case_document
from sitl.physics.disturbances import from_spec
from sitl.physics.plant import Plant
from sitl.runtime.inprocess import fly_in_process

BASE = tomllib.loads((resources.files("controller") / "scenarios" / "paper.toml").read_text())
PAPER = load_scenario("paper")


def _sc(inputs, **kw):
    return scenario_from_dict(case_document(BASE, inputs, **kw), "case")


def test_no_inputs_is_the_paper_flight_with_the_first_ratio():
    sc = _sc({}, duration=2.0)
    assert sc.mass_ratios == (0.9,) and sc.inertia_ratios == (0.9,) and sc.duration == 2.0
    a = fly_in_process(Plant.from_scenario(sc), make_controller(sc, "wang_su_repaired", 0), make_trajectory(sc), 2.0, 0.002)
    b = fly_in_process(Plant.from_scenario(PAPER), make_controller(PAPER, "wang_su_repaired", 0), make_trajectory(PAPER), 2.0,
            0.002)
    assert np.array_equal(a.x, b.x)  # bit for bit
    assert BASE["simulation"]["mass_ratios"] == [0.9, 1.0, 1.1]  # the base document is not changed


def test_model_error_goes_to_the_nominal_model():
    sc = _sc({"m0_ratio": 1.2, "j0_ratio_x": 0.8, "j0_ratio_y": 1.1, "j0_ratio_z": 1.3,
              "thrust_lag_ratio": 2.0, "torque_lag_ratio": 0.5, "thrust_gain": 0.9, "torque_gain": 1.1})
    nom = sc.nominal(0)
    assert sc.vehicle.mass == 4.0 and nom.mass == pytest.approx(4.8)
    np.testing.assert_allclose(nom.inertia_diag, [0.064, 0.088, 0.182])
    assert sc.vehicle.inertia_diag == (0.08, 0.08, 0.14)
    assert sc.vehicle.thrust_lag == pytest.approx(0.1) and sc.vehicle.torque_lag == pytest.approx(0.025)
    assert nom.thrust_lag == 0.05 and nom.torque_lag == 0.05  # the controller keeps the nominal lags
    assert (sc.thrust_gain, sc.torque_gain) == (0.9, 1.1)


def test_disturbance_scale_phases_frequency_and_wind():
    inputs = {"dist_scale": 2.0, "dist_freq_scale": 0.5, "dist_phase_sin": 0.3, "dist_phase_cos": -1.0,
              "wind_n": 1.5, "wind_d": -0.5}
    dist = from_spec(_sc(inputs).disturbance)
    t = np.linspace(0.0, 20.0, 41)
    got = dist.evaluate_many(t)
    sin_amp = np.array([0.2, 0.1, 0.1, 0.1, 0.1, 0.1]) * 2.0
    cos_amp = np.array([1.5, 1.0, 2.5, 0.1, 0.1, 0.1]) * 2.0
    const = np.array([1.5, 0.0, -0.5, 0.0, 0.0, 0.0])
    want = (const + sin_amp * np.sin(0.5 * math.pi * t[:, None] + 0.3)
            + cos_amp * np.cos(0.5 * math.pi / 10 * t[:, None] - 1.0))
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_initial_position_error_and_attitude():
    sc = _sc({"init_err_n": -1.0, "init_err_d": 0.5, "init_roll_deg": 10.0, "init_pitch_deg": -5.0,
              "init_yaw_deg": 30.0})
    ref0 = make_trajectory(sc).sample(0.0)[0:3]
    x0 = sc.initial_state
    np.testing.assert_allclose(x0[0:3] - ref0, [-1.0, 3.0, 0.5])  # east: the paper's 3 m kept
    np.testing.assert_allclose(np.degrees(to_euler(x0[6:9])), [10.0, -5.0, 30.0], atol=1e-9)


def test_disturbance_inputs_need_a_harmonic_disturbance():
    doc = dict(BASE, disturbance={"kind": "paper", "scale": 1.0})
    with pytest.raises(ValueError, match="need a harmonic disturbance"):
        case_document(doc, {"dist_scale": 1.0})
    none = case_document(dict(BASE, disturbance={"kind": "none"}), {"wind_e": 2.0})
    f, _ = from_spec(scenario_from_dict(none, "c").disturbance).evaluate(3.0)
    assert f.tolist() == [0.0, 2.0, 0.0]


def test_hover_override_holds_the_reference_and_the_step_is_the_initial_error():
    from sitl.campaign.spec import load_spec
    from sitl.campaign.task import make_tasks
    from tests.campaign_harness import ROOT

    spec = load_spec(ROOT / "campaigns" / "hover-step.toml")
    task = make_tasks(spec, 1, ["wang_su_repaired"])[0]
    sc = scenario_from_dict(task["doc"], "case")
    traj = make_trajectory(sc)
    for t in (0.0, 7.3, 19.9):
        np.testing.assert_allclose(traj.sample(t)[0:3], [0.0, 0.0, -5.0], atol=1e-12)
    step = [task["inputs"][f"init_err_{a}"] for a in "ned"]
    np.testing.assert_allclose(sc.initial_state[0:3], np.array([0.0, 0.0, -5.0]) + step)
