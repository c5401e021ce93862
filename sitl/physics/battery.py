"""The battery: a pack drained by the power the rotors need for the thrust flown.

Power from momentum theory: a hovering rotor of disc area ``A`` producing
thrust ``t`` needs the ideal induced power ``t^1.5 / sqrt(2 rho A)``; with
``n`` rotors sharing the thrust ``T`` and a figure of merit ``FM`` (the
rotor's efficiency against that ideal), the shaft power is
``T^1.5 / (FM sqrt(2 rho n A))``, and the pack delivers it through the
motors and controllers (efficiency ``eta``) plus the avionics' constant
draw::

    P = T^1.5 / (FM eta sqrt(2 rho n A)) + V I_avionics,    I = P / V

(a hover figure used for every flight: forward flight, which needs less
power, is counted as hover; said once here). The pack: ``n_cells`` in
series, each with an open-circuit voltage linear in the state of charge
between ``BAT1_V_EMPTY`` and ``BAT1_V_CHARGED`` (PX4's model for its estimate),
the internal resistance ``BAT1_R_INTERNAL`` per cell dropping the terminal
voltage under load; the charge drains by ``I dt``.

PX4's SITL shortcut: with ``SIM_BAT_DRAIN`` > 0 the state of charge instead
falls linearly from full in that many seconds (what flies does not matter),
and in both cases it never goes below ``SIM_BAT_MIN_PCT`` (PX4's 50 % floor
keeps a long simulation out of the battery failsafe; set 0 to test it).
Departure: PX4's SITL defaults ``SIM_BAT_DRAIN`` to 60 s; here 0, the pack
model, so the battery says what the flight costs.

Integrated at :data:`UPDATE_S` of simulated time (the thrust is sampled
there); deterministic like the plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from controller.params import param

__all__ = ["BatterySettings", "Battery", "UPDATE_S"]

UPDATE_S = 0.1  # s, simulated: how often the pack is integrated (and reported)


@dataclass(frozen=True)
class BatterySettings:
    """The pack and the rotors that drain it (PX4 v1.15's names, BAT1_* for the first battery, where PX4 has the setting)."""

    n_cells: float = param(6.0, "BAT1_N_CELLS", 1.0, 14.0, "", "cells in series", integer=True)
    capacity_mah: float = param(5000.0, "BAT1_CAPACITY", 100.0, 100000.0, "mAh", "pack capacity")
    v_charged: float = param(4.05, "BAT1_V_CHARGED", 3.5, 4.4, "V", "cell voltage when full (open circuit)")
    v_empty: float = param(3.5, "BAT1_V_EMPTY", 2.8, 4.0, "V", "cell voltage when empty (open circuit)")
    r_internal: float = param(0.005, "BAT1_R_INTERNAL", 0.0, 0.2, "Ohm", "internal resistance per cell")
    drain_s: float = param(0.0, "SIM_BAT_DRAIN", 0.0, 86400.0, "s", "drain linearly in this time; 0 the pack model")
    min_pct: float = param(50.0, "SIM_BAT_MIN_PCT", 0.0, 100.0, "%", "the charge never goes below this")
    rotors: float = param(4.0, "SIM_ROTORS", 1.0, 12.0, "", "rotors sharing the thrust", integer=True)
    rotor_diameter: float = param(0.33, "SIM_ROTOR_DIAM", 0.05, 2.0, "m", "rotor diameter")
    figure_of_merit: float = param(0.65, "SIM_ROTOR_FM", 0.3, 0.85, "", "rotor figure of merit")
    efficiency: float = param(0.8, "SIM_PWR_EFF", 0.3, 1.0, "", "motor and ESC efficiency")
    avionics_a: float = param(0.5, "SIM_AVIONICS_A", 0.0, 20.0, "A", "constant draw of the avionics")
    air_density: float = 1.225  # kg/m^3, sea-level standard atmosphere

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)) or v < 0:
                raise ValueError(f"battery setting {f.name} = {v!r}: must be a finite number >= 0")
        if self.v_empty >= self.v_charged:
            raise ValueError(f"battery: BAT1_V_EMPTY {self.v_empty} V must be below BAT1_V_CHARGED {self.v_charged} V")

    def shaft_power(self, thrust: float) -> float:
        """Momentum-theory power (W) to produce ``thrust`` (N), shared by the rotors, at the rotors' shafts."""
        area = math.pi * (0.5 * self.rotor_diameter) ** 2
        t = max(float(thrust), 0.0)
        return t ** 1.5 / (self.figure_of_merit * math.sqrt(2.0 * self.air_density * self.rotors * area))


class Battery:
    """The pack's state: charge (0-1), terminal voltage, current, energy used."""

    def __init__(self, settings: BatterySettings = BatterySettings(), t0: float = 0.0) -> None:
        self.settings = settings
        self.t = float(t0)
        self.t0 = float(t0)
        self.soc = 1.0  # state of charge, 0..1
        self.used_mah = 0.0
        self.current_a = settings.avionics_a
        self.voltage_v = self.open_circuit(1.0) - self.current_a * settings.r_internal * settings.n_cells

    def open_circuit(self, soc: float) -> float:
        s = self.settings
        return s.n_cells * (s.v_empty + soc * (s.v_charged - s.v_empty))

    def step(self, t: float, thrust: float) -> None:
        """Advance to ``t`` (s) with the actuator ``thrust`` (N) held since the last step."""
        s = self.settings
        h = float(t) - self.t
        if h <= 0.0:
            return
        ocv = self.open_circuit(self.soc)
        r = s.r_internal * s.n_cells
        p_elec = s.shaft_power(thrust) / s.efficiency
        # P = (OCV - I R) I: the smaller root (the physical one), then the avionics' draw
        disc = ocv * ocv - 4.0 * r * p_elec
        i_motors = (ocv - math.sqrt(disc)) / (2.0 * r) if r > 0.0 and disc >= 0.0 else p_elec / max(ocv, 1e-6)
        self.current_a = i_motors + s.avionics_a
        self.voltage_v = ocv - self.current_a * r
        self.used_mah += self.current_a * h / 3.6
        floor = s.min_pct / 100.0
        if s.drain_s > 0.0:
            soc = 1.0 - (float(t) - self.t0) / s.drain_s
        else:
            soc = self.soc - self.current_a * h / (3.6 * s.capacity_mah)
        self.soc = max(floor, min(1.0, soc))
        self.t = float(t)

    @property
    def remaining(self) -> float:
        """State of charge, 0..1."""
        return self.soc
