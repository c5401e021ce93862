"""Package boundaries: controller never imports sitl or link, link never sitl; no cycles (inside link/ too); tests."""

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
    "params": {"model", "transport"},  # the server answers wire.ParamRequest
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


# ------------------------------------------------------------------ inside link/
def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


LINK_MODULES = {_module_name(p): p for p in (ROOT / "link").rglob("*.py")}


def _link_imports(path: Path) -> set[str]:
    """The link modules ``path`` imports (anywhere in it, TYPE_CHECKING blocks too), with their packages."""
    tree = ast.parse(path.read_text(), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            assert node.level == 0, f"{path}: relative import"
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)  # `from link import x`: x may be a module
    me = _module_name(path)
    # a module's own packages are being imported already when it runs: they are not what it depends on
    # (a package's __init__ that re-exports its modules is no cycle)
    mine = {".".join(me.split(".")[:i]) for i in range(1, me.count(".") + 1)}
    out = set()
    for name in names:
        parts = name.split(".")
        out.update(".".join(parts[:i]) for i in range(1, len(parts) + 1) if ".".join(parts[:i]) in LINK_MODULES)
    return out - {me} - mine


def test_no_import_cycle_inside_link():
    graph = {m: _link_imports(p) for m, p in LINK_MODULES.items()}
    done: set[str] = set()

    def visit(m: str, path: list[str]) -> None:
        if m in path:
            raise AssertionError("import cycle in link/: " + " -> ".join(path[path.index(m):] + [m]))
        if m in done:
            return
        for dep in sorted(graph[m]):
            visit(dep, path + [m])
        done.add(m)

    for m in sorted(graph):
        visit(m, [])


def test_only_the_entry_point_imports_the_adapter():
    """The protocol parts get a LinkContext, never the Adapter (link/__main__.py builds it)."""
    users = sorted(m for m, p in LINK_MODULES.items() if "link.adapter" in _link_imports(p))
    assert users == ["link.__main__"]


@pytest.mark.parametrize("module", sorted(m for m in LINK_MODULES if not m.endswith("__main__")
                                          and not LINK_MODULES[m].name == "__init__.py"))
def test_every_link_module_declares_what_it_exports(module):
    import importlib

    mod = importlib.import_module(module)
    assert isinstance(getattr(mod, "__all__", None), list), f"{module} has no __all__"
    missing = [name for name in mod.__all__ if not hasattr(mod, name)]
    assert not missing, f"{module}.__all__ names what it does not define: {missing}"
    assert mod.__doc__ and mod.__doc__.strip(), f"{module} has no docstring"


# ------------------------------------------------------------------ tests/
def test_no_test_module_imports_another():
    """What tests share lives in the harness (tests/link_harness.py, tests/procfs.py), not in a test module."""
    offenders = []
    for path in sorted((ROOT / "tests").glob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            offenders += [f"{path.name} imports {n}" for n in names
                          if n.split(".")[-1].startswith("test_") or n.startswith("tests.test_")]
    assert offenders == []
