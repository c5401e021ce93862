"""Package boundaries: controller never imports sitl or link; link never imports sitl; no cycles."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("sitl", "controller", "link")
# The console script is the one place that starts every part.
ENTRY_POINTS = {ROOT / "sitl" / "cli.py", ROOT / "sitl" / "runtime" / "launcher.py"}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out & set(PACKAGES)


def _package_imports(pkg: str, skip_entry_points: bool = True) -> set[str]:
    deps = set()
    for path in (ROOT / pkg).rglob("*.py"):
        if skip_entry_points and path in ENTRY_POINTS:
            continue
        deps |= _imports(path) - {pkg}
    return deps


def test_controller_is_standalone():
    assert _package_imports("controller") == set()


def test_link_reaches_the_plant_only_over_zenoh():
    assert "sitl" not in _package_imports("link")


@pytest.mark.parametrize("pkg", PACKAGES)
def test_no_import_cycles(pkg):
    graph = {p: _package_imports(p) for p in PACKAGES}
    seen, stack = set(), [pkg]
    while stack:
        for dep in graph[stack.pop()]:
            assert dep != pkg, f"import cycle through {pkg}: {graph}"
            if dep not in seen:
                seen.add(dep)
                stack.append(dep)


def test_one_wire_schema():
    """Only controller/transport/wire.py defines the message header; nobody packs its own."""
    hits = [p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py") if 'b"VT"' in p.read_text()]
    assert hits == [ROOT / "controller" / "transport" / "wire.py"]


# ---- inside controller/: each subpackage may import only the ones listed -------------------------
CONTROLLER_LAYERS = {
    "math": set(),
    "model": set(),
    "params": set(),
    "laws": {"math", "model", "params"},
    "trajectory": {"model"},
    "estimation": {"model", "math", "params"},
    "transport": {"model", "estimation"},
    "autopilot": {"math", "model", "params", "laws", "trajectory", "transport"},
    "scenario": {"model", "trajectory", "laws"},
}


def _controller_deps(path: Path) -> set[str]:
    """The controller subpackages ``path`` imports (at any depth of the file)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    out = set()
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module] + ([f"{node.module}.{a.name}" for a in node.names] if node.module == "controller" else [])
        for n in names:
            parts = n.split(".")
            if parts[0] == "controller" and len(parts) > 1:
                out.add(parts[1])
    return out


@pytest.mark.parametrize("sub", sorted(CONTROLLER_LAYERS))
def test_controller_subpackage_imports_only_its_layers(sub):
    base = ROOT / "controller"
    files = [base / f"{sub}.py"] if (base / f"{sub}.py").exists() else list((base / sub).rglob("*.py"))
    assert files, sub
    bad = {}
    for f in files:
        extra = _controller_deps(f) - CONTROLLER_LAYERS[sub] - {sub, "scenarios"}
        if extra:
            bad[str(f.relative_to(ROOT))] = sorted(extra)
    assert not bad, f"controller/{sub} may import only {sorted(CONTROLLER_LAYERS[sub])}: {bad}"


def test_every_controller_subpackage_has_a_layer():
    base = ROOT / "controller"
    subs = {p.name for p in base.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    subs |= {p.stem for p in base.glob("*.py") if not p.stem.startswith("__")}
    assert subs == set(CONTROLLER_LAYERS)
