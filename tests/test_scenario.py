"""controller.scenario: the shipped paper scenario and the loader."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.scenario import load_scenario, make_controller, make_trajectory, shipped_scenarios


def test_paper_scenario_is_section_vi():
    s = load_scenario("paper")
    assert "paper" in shipped_scenarios()
    assert s.vehicle.mass == 4.0 and s.vehicle.inertia_diag == (0.08, 0.08, 0.14)
    x0 = s.initial_state
    np.testing.assert_array_equal(x0[0:3], [2.0, 3.0, 5.0])
    assert np.all(x0[3:12] == 0.0)
    assert x0[12] == pytest.approx(s.vehicle.mass * s.vehicle.gravity)
    assert (s.plant_dt, s.control_dt, s.duration) == (0.001, 0.002, 100.0)
    assert s.mass_ratios == (0.9, 1.0, 1.1) and s.inertia_ratios == s.mass_ratios
    assert not s.ground
    assert s.spiral.omega == pytest.approx(math.pi / 25)
    g = s.controller("wang_su_repaired").gains
    assert (g["k1"], g["k2"], g["k3"], g["k4"]) == (1.0, 3.5, 2.0, 0.2)
    assert (g["k_a1"], g["k_a2"], g["k_b1"], g["k_b2"], g["eps1"]) == (1.5, 1.5, 2.5, 2.5, 0.1)
    assert s.vehicle.thrust_lag == 0.05  # eps2 = 0.05 with K/t = 1
    assert s.paper_table_1["proposed"] == (0.0660, 0.0640, 0.0396)
    assert s.paper_table_1["adaptive_backstepping"] == (0.2039, 0.4250, 0.2392)
    assert [c.name for c in s.controllers] == ["wang_su_paper", "wang_su_repaired", "se3", "backstepping"]
    assert s.nominal(0).mass == pytest.approx(3.6)


def test_scenario_disturbance_equals_eqs_59_60():
    from sitl.physics.disturbances import PaperDisturbance, from_spec

    d = from_spec(load_scenario("paper").disturbance)
    ref = PaperDisturbance()
    t = np.linspace(0.0, 100.0, 1001)
    np.testing.assert_allclose(d.evaluate_many(t), ref.evaluate_many(t), atol=1e-15)


def test_make_controller_and_trajectory():
    s = load_scenario("paper")
    c = make_controller(s, "wang_su_paper", 0)
    assert c.variant == "paper" and c.gains.k2 == 3.5 and c.nominal.mass == pytest.approx(3.6)
    assert c.dt == s.control_dt
    ref = make_trajectory(s).sample(12.5)
    assert ref[1] == pytest.approx(5.0)  # 5 sin(pi/2)


def test_bad_files_are_rejected(tmp_path):
    text = (load_scenario.__globals__["resources"].files("controller") / "scenarios" / "paper.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("plant_dt = 0.001", "plant_dt = 0.0015"))
    with pytest.raises(ValueError, match="multiple"):
        load_scenario(bad)
    bad.write_text(text.replace("mass = 4.0", "mass = -4.0"))
    with pytest.raises(ValueError):
        load_scenario(bad)
    bad.write_text(text.replace("k2 = 3.5", "k_two = 3.5"))
    s = load_scenario(bad)
    with pytest.raises(ValueError, match="k_two"):
        make_controller(s, "wang_su_repaired", 0)
    bad.write_text("not toml [")
    with pytest.raises(ValueError):
        load_scenario(bad)
    with pytest.raises(ValueError):
        load_scenario("no_such_scenario")


def test_per_axis_inertia_nominal_lags_and_actuator_gains(tmp_path):
    text = (load_scenario.__globals__["resources"].files("controller") / "scenarios" / "paper.toml").read_text()
    f = tmp_path / "s.toml"
    f.write_text(text.replace("inertia_ratios = [0.9, 1.0, 1.1]", "inertia_ratios = [[0.8, 0.9, 1.2], 1.0, 1.1]")
                 .replace("torque_max = 3.0", "torque_max = 3.0\nthrust_gain = 0.9\ntorque_gain = 1.2\nthrust_lag = 0.1\n"
                          "[nominal]\nthrust_lag = 0.05")
                 .replace("thrust_lag = 0.05                         # s, open", "# (moved)"))
    s = load_scenario(f)
    assert s.inertia_ratios == ((0.8, 0.9, 1.2), 1.0, 1.1)
    nom = s.nominal(0)
    np.testing.assert_allclose(nom.inertia_diag, [0.064, 0.072, 0.168])
    assert s.vehicle.thrust_lag == 0.1 and nom.thrust_lag == 0.05 and nom.torque_lag == 0.05
    assert (s.thrust_gain, s.torque_gain) == (0.9, 1.2)
    assert s.nominal(1).inertia_diag == s.vehicle.inertia_diag
    paper = load_scenario("paper")
    assert (paper.thrust_gain, paper.torque_gain, paper.nominal_thrust_lag) == (1.0, 1.0, None)
    f.write_text(text.replace("inertia_ratios = [0.9, 1.0, 1.1]", "inertia_ratios = [[0.8, 0.9], 1.0, 1.1]"))
    with pytest.raises(ValueError, match="inertia"):
        load_scenario(f)
    f.write_text(text.replace("torque_max = 3.0", "torque_max = 3.0\nthrust_gain = -1.0"))
    with pytest.raises(ValueError, match="gain"):
        load_scenario(f)
