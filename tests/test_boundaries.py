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
    "transport": {"model", "estimation", "flightlog"},
    "flightlog": {"math", "model"},
    "autopilot": {"math", "model", "params", "laws", "trajectory", "transport"},
    "scenario": {"model", "trajectory", "laws"},
    "gains_file": {"params"},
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


# ---- inside sitl/: each part may import only the ones listed (the lower layers) ----------------------
SITL_LAYERS = {
    "sensors": set(),
    "physics": {"sensors"},
    "runtime": {"physics", "sensors", "report"},
    "report": set(),
    "logs": {"report"},
    "api": {"runtime", "physics", "sensors", "report"},
    "campaign": {"runtime", "physics", "sensors", "report"},
    "fly": {"api", "runtime", "physics", "sensors", "report"},
    "paper_noise": {"runtime", "physics", "sensors"},
    "paper": {"paper_noise", "runtime", "physics", "sensors"},
    "pytest_plugin": {"api"},
    "tune": {"campaign", "runtime", "physics", "sensors", "report"},
    "cli": {"api", "campaign", "docs", "fly", "logs", "paper", "paper_noise", "physics", "report", "runtime", "sensors", "tune"},
    "docs": {"api", "campaign", "fly", "paper", "paper_noise", "physics", "report", "runtime", "sensors"},
    "__main__": {"runtime"},
    "__init__": set(),
}


def _sitl_deps(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    out = set()
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module] + ([f"{node.module}.{a.name}" for a in node.names] if node.module == "sitl" else [])
        out.update(n.split(".")[1] for n in names if n.split(".")[0] == "sitl" and "." in n)
    return out


def _sitl_part(path: Path) -> str:
    rel = path.relative_to(ROOT / "sitl").parts
    return rel[0] if len(rel) > 1 else rel[0][:-3]


def test_sitl_parts_import_only_their_layers():
    bad = {}
    for f in (ROOT / "sitl").rglob("*.py"):
        part = _sitl_part(f)
        assert part in SITL_LAYERS, f"{f.relative_to(ROOT)}: give sitl/{part} a layer in SITL_LAYERS"
        extra = _sitl_deps(f) - SITL_LAYERS[part] - {part}
        if extra:
            bad[str(f.relative_to(ROOT))] = sorted(extra)
    assert not bad, f"sitl parts importing above their layer: {bad}"


# ---- every package: no import cycle between modules ------------------------------------------------
def _modules(pkg: str) -> dict[str, Path]:
    return {_module_name(p): p for p in (ROOT / pkg).rglob("*.py")}


def _runtime_nodes(tree: ast.AST):
    """Every node of ``tree`` but those under ``if TYPE_CHECKING:`` (imports for annotations only: no import cycle)."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.If) and getattr(node.test, "id", getattr(node.test, "attr", None)) == "TYPE_CHECKING":
            yield from (n for child in node.orelse for n in ast.walk(child))
            continue
        yield node
        yield from _runtime_nodes(node)


def _module_imports(path: Path, known: dict[str, Path]) -> set[str]:
    """The modules of ``known`` that ``path`` imports when it runs, its own packages left out (they are
    importing it)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    names = set()
    for node in _runtime_nodes(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)
    me = _module_name(path)
    mine = {".".join(me.split(".")[:i]) for i in range(1, me.count(".") + 1)}
    out = set()
    for name in names:
        parts = name.split(".")
        out.update(".".join(parts[:i]) for i in range(1, len(parts) + 1) if ".".join(parts[:i]) in known)
    return out - {me} - mine


@pytest.mark.parametrize("pkg", PACKAGES)
def test_no_import_cycle_between_modules(pkg):
    known = _modules(pkg)
    graph = {m: _module_imports(p, known) for m, p in known.items()}
    done: set[str] = set()

    def visit(m: str, path: list[str]) -> None:
        if m in path:
            raise AssertionError(f"import cycle in {pkg}/: " + " -> ".join(path[path.index(m):] + [m]))
        if m in done:
            return
        for dep in sorted(graph[m]):
            visit(dep, path + [m])
        done.add(m)

    for m in sorted(graph):
        visit(m, [])


# ---- modules used from outside their package say what they export ----------------------------------
def _defines_public_names(tree: ast.Module) -> bool:
    return any(isinstance(n, (ast.ClassDef, ast.FunctionDef)) and not n.name.startswith("_") for n in tree.body) or \
        any(isinstance(n, ast.Assign) and any(isinstance(t, ast.Name) and not t.id.startswith("_") for t in n.targets)
            for n in tree.body)


def _used_from_outside() -> dict[str, set[str]]:
    """Module -> the files outside its top package (or in tests/, benchmarks/) that import it."""
    known = {m: p for pkg in PACKAGES for m, p in _modules(pkg).items()}
    users: dict[str, set[str]] = {}
    files = [p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")]
    files += list((ROOT / "tests").glob("*.py")) + list((ROOT / "benchmarks").glob("*.py"))
    for f in files:
        top = f.relative_to(ROOT).parts[0]
        tree = ast.parse(f.read_text(), filename=str(f))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            for n in names:
                if n in known and n.split(".")[0] != top:
                    users.setdefault(n, set()).add(str(f.relative_to(ROOT)))
    return users


def test_modules_used_from_outside_declare_what_they_export():
    known = {m: p for pkg in PACKAGES for m, p in _modules(pkg).items()}
    missing = []
    for m in sorted(_used_from_outside()):
        if m.endswith("__main__"):
            continue
        tree = ast.parse(known[m].read_text())
        has_all = any(isinstance(n, ast.Assign) and any(getattr(t, "id", None) == "__all__" for t in n.targets)
                      for n in tree.body)
        if not has_all and _defines_public_names(tree):  # a bare package namespace needs none
            missing.append(m)
    assert missing == [], f"used from outside their package without __all__: {missing}"


# ---- no module over 500 lines unless it says why -----------------------------------------------------
MAX_LINES = 500


def test_no_module_is_over_500_lines_unless_its_docstring_says_why():
    long = []
    for pkg in PACKAGES:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            rel = str(f.relative_to(ROOT))
            text = f.read_text()
            if text.count("\n") <= MAX_LINES:
                continue
            doc = ast.get_docstring(ast.parse(text)) or ""
            if f"{MAX_LINES} lines" not in doc:
                long.append(f"{rel} ({text.count(chr(10))} lines)")
    assert long == [], f"over {MAX_LINES} lines with no reason in the docstring ('Over {MAX_LINES} lines: ...'): {long}"


# ---- one definition per public name -------------------------------------------------------------------
#: Public names allowed more than once, and why. ``main`` / ``build_parser``: each command line module's
#: entry point, by convention. ``Mission``: link.mission.files.Mission is a mission file's items (the public
#: sitl.api name), controller.autopilot.mission.validate.Mission the autopilot's checked mission.
ALLOWED_DUPLICATES = {"main", "build_parser", "Mission"}


def _public_definitions() -> dict[str, list[str]]:
    files = [p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))]
    files += [p for p in sorted((ROOT / "tests").glob("*.py")) if not p.name.startswith(("test_", "conftest"))]
    defs: dict[str, list[str]] = {}
    for p in files:
        for node in ast.parse(p.read_text(), filename=str(p)).body:
            if isinstance(node, (ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and not node.name.startswith("_"):
                defs.setdefault(node.name, []).append(str(p.relative_to(ROOT)))
    return defs


def test_public_names_are_unique():
    """A public class or function is defined once in controller/, sitl/, link/ and the tests' harnesses."""
    dup = {n: v for n, v in _public_definitions().items() if len(v) > 1}
    assert set(dup) - ALLOWED_DUPLICATES == set(), {n: dup[n] for n in set(dup) - ALLOWED_DUPLICATES}
    assert ALLOWED_DUPLICATES <= set(dup), f"no longer defined twice, drop from ALLOWED_DUPLICATES: " \
                                           f"{ALLOWED_DUPLICATES - set(dup)}"
