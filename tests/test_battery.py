"""sitl/physics/battery.py: momentum-theory power, the pack's voltage and charge, PX4's SITL drain and floor."""

from __future__ import annotations

import math

import pytest

from controller.params import with_param
from sitl.physics.battery import Battery, BatterySettings

HOVER = 4.0 * 9.81  # N, the 4 kg vehicle


def test_hover_current_is_the_momentum_theory_power_over_the_voltage():
    s = BatterySettings()
    b = Battery(s)
    b.step(0.1, HOVER)
    area = math.pi * (s.rotor_diameter / 2) ** 2
    p_ideal = HOVER ** 1.5 / math.sqrt(2 * s.air_density * s.rotors * area)
    p_elec = p_ideal / (s.figure_of_merit * s.efficiency)
    assert b.current_a == pytest.approx(p_elec / b.voltage_v + s.avionics_a, rel=1e-3)
    assert 400.0 < p_elec < 700.0 and 15.0 < b.current_a < 35.0  # a plausible 4 kg hover on 6S


def test_the_charge_drains_with_the_current_and_the_voltage_sags():
    b = Battery(with_param(BatterySettings(), "SIM_BAT_MIN_PCT", 0.0))
    v0 = b.open_circuit(1.0)
    t = 0.0
    while t < 300.0:
        t += 0.1
        b.step(t, HOVER)
    used = b.used_mah
    assert b.remaining == pytest.approx(1.0 - used / 5000.0, rel=1e-9)
    assert b.voltage_v < v0 and used == pytest.approx(b.current_a * 300.0 / 3.6, rel=0.05)


def test_px4_drain_shortcut_and_floor():
    s = with_param(with_param(BatterySettings(), "SIM_BAT_DRAIN", 100.0), "SIM_BAT_MIN_PCT", 30.0)
    b = Battery(s)
    b.step(50.0, 0.0)
    assert b.remaining == pytest.approx(0.5)
    b.step(95.0, HOVER)
    assert b.remaining == pytest.approx(0.3)  # held at the floor


def test_bad_settings_are_refused_by_name():
    with pytest.raises(ValueError, match="BAT_V_EMPTY"):
        BatterySettings(v_empty=4.1, v_charged=4.0)
    with pytest.raises(ValueError, match="capacity_mah"):
        BatterySettings(capacity_mah=math.nan)
    with pytest.raises(ValueError, match="rotor_diameter"):
        BatterySettings(rotor_diameter=-1.0)
