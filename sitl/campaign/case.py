"""The inputs a campaign samples, and the scenario of one case built from them.

A case is the base scenario (a parsed scenario TOML, the layout of
``controller/scenarios/paper.toml``) with some of its parameters changed by
the case's inputs. :data:`INPUTS` is the vocabulary: each input's unit, the
values it may take, and what it changes. :func:`case_document` applies a
case's inputs to a copy of the base document; the same document is flown in
process (:func:`controller.scenario.scenario_from_dict`) or written to a TOML
file for the three-process stack, so both paths fly the same case.

The true vehicle stays the base scenario's; the controller's nominal model
carries the model error (``m0 = m0_ratio m``, ``J0 = j0_ratio J`` per axis,
the nominal actuator lags the base scenario's while the true ones are scaled
by ``*_lag_ratio``). A gain input ``gains.CONTROLLER.FIELD`` changes that
controller's gain only.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

__all__ = ["Input", "INPUTS", "GAIN_INPUT", "gain_input", "case_document", "with_controller_gains",
           "initial_attitude_mrp"]


@dataclass(frozen=True)
class Input:
    """One input a campaign may sample."""

    name: str
    unit: str
    low: float  # the values it may take: low < v < high (open), or low <= v when closed_low
    high: float
    closed_low: bool
    help: str

    def admits(self, v: float) -> bool:
        above = v >= self.low if self.closed_low else v > self.low
        return math.isfinite(v) and above and v < self.high

    @property
    def domain(self) -> str:
        return f"{'[' if self.closed_low else '('}{self.low:g}, {self.high:g})"


def _inputs(*rows) -> dict[str, Input]:
    return {r[0]: Input(*r) for r in rows}


_INF = math.inf
INPUTS: dict[str, Input] = _inputs(
    ("m0_ratio", "", 0.0, _INF, False, "nominal mass over true mass, m0/m (eq. 9)"),
    ("j0_ratio_x", "", 0.0, _INF, False, "nominal over true inertia, Jx0/Jx"),
    ("j0_ratio_y", "", 0.0, _INF, False, "Jy0/Jy"),
    ("j0_ratio_z", "", 0.0, _INF, False, "Jz0/Jz"),
    ("dist_scale", "", 0.0, _INF, True, "amplitude of the harmonic disturbance (59)-(60), times the scenario's"),
    ("dist_freq_scale", "", 0.0, _INF, False, "both frequencies of the disturbance, times the scenario's"),
    ("dist_phase_sin", "rad", -_INF, _INF, False, "phase of the sin term of every disturbance channel"),
    ("dist_phase_cos", "rad", -_INF, _INF, False, "phase of the cos term of every disturbance channel"),
    ("wind_n", "N", -_INF, _INF, False, "constant force added to d1, north"),
    ("wind_e", "N", -_INF, _INF, False, "constant force added to d1, east"),
    ("wind_d", "N", -_INF, _INF, False, "constant force added to d1, down"),
    ("init_err_n", "m", -_INF, _INF, False, "initial position minus the reference at t0, north"),
    ("init_err_e", "m", -_INF, _INF, False, "initial position error, east"),
    ("init_err_d", "m", -_INF, _INF, False, "initial position error, down"),
    ("init_roll_deg", "deg", -90.0, 90.0, False, "initial roll (the scenario starts level)"),
    ("init_pitch_deg", "deg", -90.0, 90.0, False, "initial pitch"),
    ("init_yaw_deg", "deg", -180.0, 180.0, True, "initial heading"),
    ("thrust_lag_ratio", "", 0.0, _INF, False, "true thrust lag over the nominal one (eq. 16)"),
    ("torque_lag_ratio", "", 0.0, _INF, False, "true torque lag over the nominal one"),
    ("thrust_gain", "", 0.0, _INF, False, "true thrust delivered over commanded"),
    ("torque_gain", "", 0.0, _INF, False, "true torque delivered over commanded"),
)


#: A controller gain as an input: ``gains.CONTROLLER.FIELD`` (a field of the controller's gains dataclass).
GAIN_INPUT = Input("gains.CONTROLLER.FIELD", "", 0.0, _INF, True, "a gain of one controller (the others keep theirs)")


def gain_input(name: str) -> tuple[str, str] | None:
    """``(controller, field)`` of a gain input name ``gains.CONTROLLER.FIELD``, else None."""
    parts = name.split(".")
    return (parts[1], parts[2]) if len(parts) == 3 and parts[0] == "gains" and all(parts) else None


def with_controller_gains(d: dict, controller: str, gains: Mapping[str, float], *, new_name: str | None = None,
                          label: str | None = None) -> None:
    """In scenario document ``d`` (changed in place): ``controller`` with ``gains`` over its own, in a gains
    table of its own (controllers that shared a table keep theirs); ``new_name``: a new controller entry
    (a preset of ``controller``) instead."""
    ctrls = d.get("controllers", [])
    src = next((c for c in ctrls if c.get("name") == controller), None)
    if src is None:
        raise ValueError(f"no controller {controller!r} in the scenario")
    entry = src if new_name is None else dict(copy.deepcopy(src), name=new_name)
    if new_name is not None:
        ctrls.append(entry)
    if label is not None:
        entry["label"] = label
    tables = d.setdefault("gains", {})
    own = f"campaign_{entry['name']}"
    table = dict(tables.get(src.get("gains", ""), {}))
    table.update({k: float(v) for k, v in gains.items()})
    tables[own] = table
    entry["gains"] = own


def initial_attitude_mrp(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """MRP of the body-to-earth rotation ``Rz(yaw) Ry(pitch) Rx(roll)`` (rad)."""
    from controller.math.mrp import from_dcm, shadow

    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    R = np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])
    return shadow(from_dcm(R))


def _six(v) -> list[float]:
    a = np.broadcast_to(np.asarray(v, dtype=float), (6,))
    return [float(x) for x in a]


def case_document(base: Mapping[str, Any], inputs: Mapping[str, float], *, duration: float | None = None,
                  rms_window_start: float | None = None) -> dict:
    """A copy of the scenario document ``base`` with ``inputs`` applied (names of :data:`INPUTS`).

    The result flies one nominal model: ``mass_ratios`` and ``inertia_ratios``
    hold one entry (index 0). Raises ``ValueError`` for an input that needs a
    harmonic disturbance when the scenario has another kind.
    """
    unknown = {k for k in inputs if k not in INPUTS and gain_input(k) is None}
    if unknown:
        raise ValueError(f"unknown inputs {sorted(unknown)}")
    d = copy.deepcopy(dict(base))
    get = inputs.get
    per_controller: dict[str, dict[str, float]] = {}
    for k, v in inputs.items():
        g = gain_input(k)
        if g is not None:
            per_controller.setdefault(g[0], {})[g[1]] = float(v)
    for c, gains in per_controller.items():
        with_controller_gains(d, c, gains)
    sim = d.setdefault("simulation", {})
    if duration is not None:
        sim["duration"] = float(duration)
    if rms_window_start is not None:
        sim["rms_window_start"] = float(rms_window_start)
    # the nominal model: the base's first ratio unless the case says otherwise
    m0 = float(get("m0_ratio", sim["mass_ratios"][0]))
    j_base = sim.get("inertia_ratios", sim["mass_ratios"])[0]
    j_base = list(j_base) if isinstance(j_base, list) else [j_base] * 3
    j0 = [float(get(f"j0_ratio_{a}", j_base[i])) for i, a in enumerate("xyz")]
    sim["mass_ratios"] = [m0]
    sim["inertia_ratios"] = [j0[0]] if j0[0] == j0[1] == j0[2] else [j0]

    veh = d["vehicle"]
    nominal = d.setdefault("nominal", {})
    for kind in ("thrust", "torque"):
        if f"{kind}_lag_ratio" in inputs:
            lag = float(veh[f"{kind}_lag"])
            nominal.setdefault(f"{kind}_lag", lag)
            veh[f"{kind}_lag"] = lag * float(inputs[f"{kind}_lag_ratio"])
        if f"{kind}_gain" in inputs:
            veh[f"{kind}_gain"] = float(inputs[f"{kind}_gain"])
    if not nominal:
        del d["nominal"]

    dist_keys = ("dist_scale", "dist_freq_scale", "dist_phase_sin", "dist_phase_cos", "wind_n", "wind_e", "wind_d")
    if any(k in inputs for k in dist_keys):
        dist = d.setdefault("disturbance", {"kind": "none"})
        if dist.get("kind") == "none":
            dist.update(kind="harmonic", const=[0.0] * 6, sin_amp=[0.0] * 6, cos_amp=[0.0] * 6,
                        sin_freq=0.0, cos_freq=0.0)
        if dist.get("kind") != "harmonic":
            raise ValueError(f"inputs {sorted(k for k in dist_keys if k in inputs)} need a harmonic disturbance "
                             f"(the scenario's is {dist.get('kind')!r})")
        s = float(get("dist_scale", 1.0))
        f = float(get("dist_freq_scale", 1.0))
        for key, scale in (("sin_amp", s), ("cos_amp", s), ("sin_freq", f), ("cos_freq", f)):
            dist[key] = [a * scale for a in _six(dist.get(key, 0.0))]
        const = _six(dist.get("const", 0.0))
        for i, a in enumerate("ned"):
            const[i] += float(get(f"wind_{a}", 0.0))
        dist["const"] = const
        for term in ("sin", "cos"):
            if f"dist_phase_{term}" in inputs:
                dist[f"{term}_phase"] = [float(inputs[f"dist_phase_{term}"])] * 6

    ini = d["initial"]
    if any(f"init_err_{a}" in inputs for a in "ned"):
        from controller.scenario import make_trajectory, scenario_from_dict

        ref0 = make_trajectory(scenario_from_dict(d, "case")).sample(float(ini.get("t0", 0.0)))[0:3]
        pos = [float(p) for p in ini["pos_ned"]]
        ini["pos_ned"] = [float(ref0[i]) + float(get(f"init_err_{a}", pos[i] - ref0[i])) for i, a in enumerate("ned")]
    if any(k in inputs for k in ("init_roll_deg", "init_pitch_deg", "init_yaw_deg")):
        if any(float(v) != 0.0 for v in ini.get("sigma", [0.0, 0.0, 0.0])):
            raise ValueError("initial attitude inputs need a level initial attitude (sigma = 0) in the scenario")
        rad = [math.radians(float(get(k, 0.0))) for k in ("init_roll_deg", "init_pitch_deg", "init_yaw_deg")]
        ini["sigma"] = [float(a) for a in initial_attitude_mrp(*rad)]
    return d
