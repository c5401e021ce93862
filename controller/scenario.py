"""Scenarios as data: a TOML file listing every parameter of a run, loaded into a frozen :class:`Scenario`.

The shipped scenarios live in ``controller/scenarios/*.toml`` (package data);
:func:`load_scenario` takes a shipped name (``"paper"``) or a path. This module
only parses and validates: it builds the ``VehicleModel``, the initial state
and the trajectory shape, and leaves the disturbance as a plain description
(``kind`` + coefficients) for the simulator to build, since ``controller``
never imports ``sitl``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from controller.trajectory.spiral import SpiralShape
from controller.model.vehicle import VehicleModel

__all__ = ["Scenario", "ControllerSpec", "load_scenario", "scenario_from_dict", "shipped_scenarios", "make_trajectory",
           "make_controller"]


@dataclass(frozen=True)
class ControllerSpec:
    """One controller of a scenario: where to import it, its gains and options."""

    name: str  # key in the results (JSON)
    label: str  # for tables and plots
    module: str  # e.g. "controller.laws.wang_su"
    cls: str  # class name in module
    gains_class: str  # gains dataclass name in module
    gains: Mapping[str, float]  # field overrides for the gains dataclass
    options: Mapping[str, Any]  # extra constructor keyword arguments


@dataclass(frozen=True)
class Scenario:
    """A fully specified simulation scenario (see ``controller/scenarios/paper.toml``)."""

    name: str
    description: str
    vehicle: VehicleModel  # the true plant
    t0: float  # s
    x0: tuple[float, ...]  # (16,) initial plant state, controller.transport.wire layout
    trajectory_kind: str  # "spiral"
    spiral: SpiralShape | None
    disturbance: Mapping[str, Any]  # {"kind": "none" | "constant" | "harmonic" | "paper", ...coefficients}
    ground: bool  # True: a ground plane at ground_height_ned
    ground_height_ned: float  # m
    plant_dt: float  # s
    control_dt: float  # s
    duration: float  # s
    mass_ratios: tuple[float, ...]  # m0 / m
    inertia_ratios: tuple  # J0 / J, paired with mass_ratios: each one number, or (x, y, z) per axis
    rms_window_start: float  # s
    controllers: tuple[ControllerSpec, ...]
    paper_table_1: Mapping[str, tuple[float, float, float]]  # m, per axis
    source: str  # path or package resource it was read from
    thrust_gain: float = 1.0  # true actuator effectiveness, delivered / commanded ([vehicle] thrust_gain)
    torque_gain: float = 1.0  # ([vehicle] torque_gain)
    nominal_thrust_lag: float | None = None  # s, the nominal model's lags ([nominal]); None: the vehicle's
    nominal_torque_lag: float | None = None  # s

    @property
    def initial_state(self) -> np.ndarray:
        """``x0`` as a fresh float64 array (16,)."""
        return np.array(self.x0, dtype=np.float64)

    def nominal(self, index: int) -> VehicleModel:
        """The controller's nominal model for ``mass_ratios[index]`` / ``inertia_ratios[index]``
        (with the ``[nominal]`` actuator lags when the scenario sets them)."""
        model = self.vehicle.scaled(self.mass_ratios[index], self.inertia_ratios[index])
        lags = {k: v for k, v in (("thrust_lag", self.nominal_thrust_lag), ("torque_lag", self.nominal_torque_lag))
                if v is not None}
        return replace(model, **lags) if lags else model

    def controller(self, name: str) -> ControllerSpec:
        for c in self.controllers:
            if c.name == name:
                return c
        raise KeyError(name)


def shipped_scenarios() -> list[str]:
    """Names of the scenarios shipped with the package."""
    root = resources.files("controller") / "scenarios"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def _vec(table: Mapping, key: str, n: int) -> tuple[float, ...]:
    v = table[key]
    if not isinstance(v, list) or len(v) != n:
        raise ValueError(f"{key}: expected a list of {n} numbers, got {v!r}")
    out = tuple(float(a) for a in v)
    if not all(math.isfinite(a) for a in out):
        raise ValueError(f"{key}: not finite")
    return out


def _pos(table: Mapping, key: str) -> float:
    v = float(table[key])
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{key} must be positive, got {v}")
    return v


def _frozen(d: Mapping) -> Mapping:
    return MappingProxyType({k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()})


def load_scenario(name_or_path: str | Path = "paper") -> Scenario:
    """Load a shipped scenario by name, or a TOML file by path; raises ``ValueError`` when invalid."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        text = p.read_text()
        source = str(p)
    else:
        res = resources.files("controller") / "scenarios" / f"{name_or_path}.toml"
        if not res.is_file():
            raise ValueError(f"no scenario {name_or_path!r}; shipped: {', '.join(shipped_scenarios())}")
        text = res.read_text()
        source = f"controller/scenarios/{name_or_path}.toml"
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{source}: {e}") from None
    return scenario_from_dict(d, source)


def scenario_from_dict(d: Mapping, source: str = "<dict>") -> Scenario:
    """A :class:`Scenario` from the parsed TOML document ``d`` (the layout of ``paper.toml``);
    raises ``ValueError`` naming ``source`` when invalid."""
    try:
        return _build(d, source)
    except KeyError as e:
        raise ValueError(f"{source}: missing key {e}") from None


def _build(d: dict, source: str) -> Scenario:
    v = d["vehicle"]
    vehicle = VehicleModel(
        mass=_pos(v, "mass"),
        inertia_diag=_vec(v, "inertia_diag", 3),
        gravity=float(v["gravity"]),
        thrust_lag=_pos(v, "thrust_lag"),
        torque_lag=_pos(v, "torque_lag"),
        thrust_max=_pos(v, "thrust_max"),
        torque_max=_pos(v, "torque_max"),
    )
    i = d["initial"]
    x0 = (
        _vec(i, "pos_ned", 3) + _vec(i, "vel_ned", 3) + _vec(i, "sigma", 3) + _vec(i, "omega_body", 3)
        + (float(i["thrust"]),) + _vec(i, "torque_body", 3)
    )
    tr = d["trajectory"]
    kind = tr["kind"]
    if kind != "spiral":
        raise ValueError(f"trajectory kind {kind!r} not supported (spiral)")
    spiral = SpiralShape(
        advance=float(tr["advance"]), radius=float(tr["radius"]), omega=float(tr["omega"]),
        offset_down=float(tr["offset_down"]), origin_ned=_vec(tr, "origin_ned", 3),
    )
    dist = dict(d.get("disturbance", {"kind": "none"}))
    if dist.get("kind") not in ("none", "constant", "harmonic", "paper"):
        raise ValueError(f"disturbance kind {dist.get('kind')!r} unknown")
    g = d.get("ground", {})
    s = d["simulation"]
    plant_dt, control_dt, duration = _pos(s, "plant_dt"), _pos(s, "control_dt"), _pos(s, "duration")
    n_sub = round(control_dt / plant_dt)
    if n_sub < 1 or abs(n_sub * plant_dt - control_dt) > 1e-9 * control_dt:
        raise ValueError("control_dt must be a whole multiple of plant_dt")
    mr = tuple(float(r) for r in s["mass_ratios"])
    ir = tuple(tuple(float(a) for a in r) if isinstance(r, list) else float(r) for r in s.get("inertia_ratios", mr))
    flat = [a for r in ir for a in (r if isinstance(r, tuple) else (r,))]
    if (len(ir) != len(mr) or not all(r > 0 for r in mr + tuple(flat))
            or any(isinstance(r, tuple) and len(r) != 3 for r in ir)):
        raise ValueError("mass_ratios and inertia_ratios: positive, same length (an inertia ratio: one number or 3)")
    gains_t, gains_q = float(v.get("thrust_gain", 1.0)), float(v.get("torque_gain", 1.0))
    if not (math.isfinite(gains_t) and gains_t > 0 and math.isfinite(gains_q) and gains_q > 0):
        raise ValueError("vehicle thrust_gain and torque_gain must be positive")
    nom = d.get("nominal", {})
    nom_lags = [_pos(nom, k) if k in nom else None for k in ("thrust_lag", "torque_lag")]
    gains = d.get("gains", {})
    ctrls = []
    for c in d.get("controllers", []):
        gk = c.get("gains", "")
        ctrls.append(ControllerSpec(
            name=c["name"], label=c.get("label", c["name"]), module=c["module"], cls=c["class"],
            gains_class=c["gains_class"], gains=_frozen(gains.get(gk, {})), options=_frozen(c.get("options", {})),
        ))
    names = [c.name for c in ctrls]
    if len(set(names)) != len(names):
        raise ValueError("controller names must be unique")
    table = {k: _vec(d.get("paper_table_1", {}), k, 3) for k in d.get("paper_table_1", {})}
    return Scenario(
        name=d.get("name", "scenario"), description=d.get("description", ""), vehicle=vehicle,
        t0=float(i.get("t0", 0.0)), x0=x0, trajectory_kind=kind, spiral=spiral, disturbance=_frozen(dist),
        ground=bool(g.get("enabled", False)), ground_height_ned=float(g.get("height_ned", 0.0)),
        plant_dt=plant_dt, control_dt=control_dt, duration=duration, mass_ratios=mr, inertia_ratios=ir,
        rms_window_start=float(s.get("rms_window_start", 10.0)), controllers=tuple(ctrls),
        paper_table_1=MappingProxyType(table), source=source, thrust_gain=gains_t, torque_gain=gains_q,
        nominal_thrust_lag=nom_lags[0], nominal_torque_lag=nom_lags[1],
    )


def make_trajectory(scenario: Scenario):
    """The scenario's reference trajectory (:class:`controller.trajectory.Spiral` for ``"spiral"``)."""
    from controller.trajectory.spiral import Spiral

    if scenario.trajectory_kind == "spiral":
        return Spiral(scenario.spiral)
    raise ValueError(f"trajectory kind {scenario.trajectory_kind!r} not supported")


def make_controller(scenario: Scenario, name: str, index: int):
    """Build controller ``name`` of the scenario with the nominal model of ratio ``index``.

    The controller module is imported here, by name (``ImportError`` when it
    is missing). The gains are the gains dataclass's defaults with the
    scenario's table applied; an unknown key raises ``ValueError``.
    """
    import dataclasses
    import importlib

    spec = scenario.controller(name)
    mod = importlib.import_module(spec.module)
    cls = getattr(mod, spec.cls)
    gains_cls = getattr(mod, spec.gains_class)
    known = {f.name for f in dataclasses.fields(gains_cls)}
    unknown = set(spec.gains) - known
    if unknown:
        raise ValueError(f"{name}: unknown {spec.gains_class} fields {sorted(unknown)}")
    gains = dataclasses.replace(gains_cls(), **{k: float(v) for k, v in spec.gains.items()})
    return cls(scenario.nominal(index), gains, dt=scenario.control_dt, **dict(spec.options))
