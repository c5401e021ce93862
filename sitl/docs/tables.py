"""Tables the pages hold, generated from the declarations they describe.

A page marks a generated table with two comments::

    <!-- BEGIN GENERATED parameters-flight: python -m sitl.docs writes this block -->
    | parameter | default | ... |
    <!-- END GENERATED parameters-flight -->

and :func:`regenerate` replaces what is between them with ``TABLES[name]()``.
The parameter tables come from :func:`controller.params.param_table` over
the classes that declare them: the vehicle's flight and failsafe settings
(:class:`controller.autopilot.settings.FlightSettings`, served by the
controller), the simulator's battery and rotor model
(:class:`sitl.physics.battery.BatterySettings`, served by the simulator),
and the gains of each control law (served while that law flies).

To add a table: a function returning its markdown, one entry in
:data:`TABLES`, the two markers in the page, then ``python -m sitl.docs``.
A marker whose name has no entry is an error, so a typo never leaves a stale
table behind.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Callable

__all__ = ["TABLES", "GeneratedBlockError", "Stale", "parameter_table", "mission_items", "zenoh_keys", "render", "regenerate", "pages"]

_BLOCK = re.compile(r"(<!-- BEGIN GENERATED (?P<name>[\w-]+)(?::[^>]*)? -->\n)(?P<body>.*?)(<!-- END GENERATED (?P=name) -->)",
                    re.S)
_BEGIN = re.compile(r"<!-- BEGIN GENERATED ([\w-]+)")


class GeneratedBlockError(ValueError):
    """A page's generated block that cannot be written (unknown name, a BEGIN without its END)."""


def _cell(text: str) -> str:
    """``text`` for a table cell (a ``|`` of its own escaped)."""
    return text.replace("|", "\\|")


def _number(value: float) -> str:
    return f"{value:g}"


def parameter_table(cls) -> str:
    """The markdown table of the parameters ``cls`` declares (:func:`controller.params.gain` fields), in field order.

    Columns: the name a ground station sees, the default, the unit, the
    range a set must fall in (a value outside it is refused) and the meaning.
    """
    from controller.params import param_table

    defaults = {f.name: f.default for f in fields(cls)}
    rows = ["| parameter | default | unit | range | meaning |", "| --- | --- | --- | --- | --- |"]
    for spec in param_table(cls):
        kind = "whole numbers " if spec.integer else ""
        rng = f"{kind}{_number(spec.lo)} .. {_number(spec.hi)}"
        rows.append(f"| `{spec.name}` | {_number(defaults[spec.field])} | {spec.unit} | {rng} | {_cell(spec.doc)} |")
    return "\n".join(rows) + "\n"


def _flight() -> str:
    from controller.autopilot.settings import FlightSettings

    return parameter_table(FlightSettings)


def _simulator() -> str:
    from sitl.physics.battery import BatterySettings

    return parameter_table(BatterySettings)


def _gains(module: str, cls: str) -> Callable[[], str]:
    def table() -> str:
        import importlib

        return parameter_table(getattr(importlib.import_module(module), cls))

    table.__doc__ = f"The parameters of {module}.{cls}."
    return table


def mission_items() -> str:
    """The mission items the vehicle flies: the MAV_CMDs of each kind, its parameters and what it does.

    From the one capability table (:data:`controller.autopilot.mission.capability.CAPABILITY`) and its
    MAVLink names (:data:`link.mission.mapping.KIND_OF_COMMAND`), so it lists exactly what an upload accepts.
    """
    from controller.autopilot.mission.capability import CAPABILITY, Frame
    from link.mission.mapping import KIND_OF_COMMAND, command_name

    by_kind: dict = {}
    for cmd, kind in KIND_OF_COMMAND.items():
        by_kind.setdefault(kind, []).append(command_name(cmd))
    frames = {Frame.LOCAL_NED: "LOCAL_NED", Frame.GLOBAL_RELATIVE: "GLOBAL_RELATIVE_ALT(_INT)",
              Frame.GLOBAL_AMSL: "GLOBAL(_INT)", Frame.NONE: "MISSION"}
    rows = ["| MAV_CMD | parameters | frames | what the vehicle does |", "| --- | --- | --- | --- |"]
    for kind, names in by_kind.items():
        spec = CAPABILITY.spec(kind)
        params = "; ".join(f"param{i} {rng.describe()}" for i, rng in enumerate(spec.params, 1) if rng is not None)
        where = ", ".join(frames[f] for f in Frame if f in spec.frames)
        cmds = ", ".join(f"`{n}`" for n in names)
        rows.append(f"| {cmds} | {_cell(params or 'none')} | {where} | {_cell(spec.doc)} |")
    return "\n".join(rows) + "\n"


def zenoh_keys() -> str:
    """Each zenoh key of a vehicle and the roles that may use it (:mod:`controller.transport.keys`).

    The same tables build zenoh's access-control list, so this is what the processes are allowed to do.
    """
    from controller.transport.keys import ANSWERERS, PUBLISHERS, QUERIERS, TOKEN_ROLES

    rows = ["| key (`vtol/<id>/...`) | kind | put or answered by | queried by |", "| --- | --- | --- | --- |"]
    for key, roles in PUBLISHERS.items():
        rows.append(f"| `{key}` | publication | {', '.join(roles)} | |")
    for key, roles in ANSWERERS.items():
        rows.append(f"| `{key}` | queryable | {', '.join(roles)} | {', '.join(QUERIERS.get(key, ()))} |")
    for role in TOKEN_ROLES:
        rows.append(f"| `alive/{role}` | liveliness token | {role} | |")
    return "\n".join(rows) + "\n"


#: Generated tables by the name their markers carry.
TABLES: dict[str, Callable[[], str]] = {
    "parameters-flight": _flight,
    "parameters-simulator": _simulator,
    "parameters-wang-su": _gains("controller.laws.wang_su", "WangSuGains"),
    "parameters-se3": _gains("controller.laws.se3", "SE3Gains"),
    "parameters-backstepping": _gains("controller.laws.backstepping", "BacksteppingGains"),
    "mission-items": mission_items,
    "zenoh-keys": zenoh_keys,
}


def render(text: str, where: str = "page") -> str:
    """``text`` with every generated block rewritten; raises :class:`GeneratedBlockError` naming ``where``."""
    begun = _BEGIN.findall(text)
    closed = [m.group("name") for m in _BLOCK.finditer(text)]
    if begun != closed:
        missing = [n for n in begun if n not in closed]
        raise GeneratedBlockError(f"{where}: BEGIN GENERATED {missing[0] if missing else begun} without its END")
    for name in closed:
        if name not in TABLES:
            raise GeneratedBlockError(f"{where}: no generated table {name!r} (known: {', '.join(TABLES)})")
    return _BLOCK.sub(lambda m: m.group(1) + TABLES[m.group("name")]() + m.group(4), text)


def pages(root: Path) -> list[Path]:
    """The pages that may hold generated blocks: ``README.md`` and every markdown file under ``docs/``."""
    root = Path(root)
    out = [root / "README.md"] if (root / "README.md").exists() else []
    return out + sorted((root / "docs").rglob("*.md"))


@dataclass(frozen=True)
class Stale:
    """A page whose generated blocks differ from what the code declares."""

    path: Path

    def __str__(self) -> str:
        return f"{self.path}: generated tables out of date (python -m sitl.docs rewrites them)"


def regenerate(root: Path, *, write: bool = True) -> list[Stale]:
    """Rewrite (``write``) or only compare the generated blocks of every page under ``root``; the stale pages."""
    stale = []
    for path in pages(root):
        text = path.read_text()
        new = render(text, str(path.relative_to(root)))
        if new != text:
            stale.append(Stale(path.relative_to(root)))
            if write:
                path.write_text(new)
    return stale
