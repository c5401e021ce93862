"""Checks that keep the README, the changelog and the manual true to the repository.

Each check reads the pages (``README.md``, ``CHANGELOG.md``, every markdown
file under ``docs/``) and returns :class:`Finding` s, one per problem, each
naming the page and the line:

- :func:`missing_paths`: a repository path a page names that is not there
  (the changelog, which may name what has moved, is not read for this nor for names).
  A path is a code span's word (or a word of a ``sh`` block) with a slash
  whose first part is a top-level entry of the repository
  (``sitl/api.py``, ``missions/paper-spiral.plan``, ``tests/test_*.py``),
  a markdown file named alone (at the top, in ``docs/`` or beside the page),
  or the target of a markdown link or image (relative to the page). Words
  that are templates (``controller/scenarios/NAME.toml``, ``vtol/<id>/state``)
  and paths under folders a run makes (``out/``) are not paths;
- :func:`missing_names`: a code span that is a dotted Python name in one of
  the packages (``sitl.api.Vehicle.run_until``, ``link.gcs.GroundStation``)
  whose module, or whose name in it, does not exist (read from the source,
  nothing is imported);
- :func:`wrong_defaults`: a parameter written with a value beside it,
  ``NAV_RCL_ACT`` (1), where the value is not the parameter's declared default;
- :func:`history_words`: an issue number, or words about how the work was
  organised or what an earlier version did, which belong nowhere but in the
  changelog's dated entries (and there without issue numbers or such words).

:func:`check` runs them all.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Finding", "check", "missing_paths", "missing_names", "wrong_defaults", "history_words", "doc_pages", "declared_defaults",
           "FORBIDDEN", "PACKAGES"]

#: The Python packages whose dotted names a page may cite.
PACKAGES = ("sitl", "controller", "link")
#: Top-level folders that runs make (never a repository path) and folders no page names.
MADE_BY_RUNS = {"out", "site", "build", "dist", ".git", "__pycache__", ".pytest_cache", ".hypothesis"}
#: Words that tell how the project was made, not what it is: (pattern, why), matched case-insensitively.
FORBIDDEN: tuple[tuple[str, str], ...] = (
    (r"\bissues?\s+#?\d+", "an issue number"),
    (r"(?<![\w&/])#\d+\b", "an issue number"),
    (r"(?<!zenoh )\bsessions?\b", "how the work was organised (write 'zenoh session' for zenoh's)"),
    (r"\bhelpers?\b", "how the work was organised"),
    (r"\bthis stop\b", "how the work was organised"),
    (r"\bthe lead\b", "how the work was organised"),
    (r"\bsub-?agents?\b", "how the work was organised"),
    (r"\bworktrees?\b", "how the work was organised"),
    (r"\bfarm-bench\b", "a tool of the machine it was measured on, not of the project"),
    (r"\bsupersedes?\b", "history: say what is, not what replaced what"),
    (r"\bwhat changed\b", "history: it goes in CHANGELOG.md"),
    (r"\bgoals? (?:are|is) (?:still )?not met\b", "history: it goes in CHANGELOG.md"),
    (r"\bshared/(?:notes|paper)\b", "a path outside the repository"),
)

_FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```", re.S | re.M)
_SPAN = re.compile(r"(?<!`)`([^`\n]+)`(?!`)")
_LINK = re.compile(r"!?\[[^\]\n]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
_PATHLIKE = re.compile(r"[\w.*-]+(?:/[\w.*-]+)+/?")
_BARE_MD = re.compile(r"[\w.-]+\.md")
_TEMPLATE_SEG = re.compile(r"[A-Z][A-Z0-9_]*(?:\.\w+)?")
_DOTTED = re.compile(rf"((?:{'|'.join(PACKAGES)})(?:\.[A-Za-z_]\w*)+)(?:\(\))?")
_DEFAULT = re.compile(r"`([A-Z][A-Z0-9_]{2,15})` \((-?\d+(?:\.\d+)?)(?=[\s;,)])")


@dataclass(frozen=True)
class Finding:
    """One problem on one page: ``page:line: what``."""

    page: str
    line: int
    what: str

    def __str__(self) -> str:
        return f"{self.page}:{self.line}: {self.what}"


def doc_pages(root: Path, *, history: bool = True) -> list[Path]:
    """The pages checked: the README, every markdown file under ``docs/`` and (``history``) the changelog.

    The changelog may name what no longer exists (a module that moved), so the checks that a
    path or a name exists leave it out; the word check reads it too.
    """
    root = Path(root)
    top = [root / n for n in ("README.md", "CHANGELOG.md") if (root / n).exists()]
    if not history:
        top = [p for p in top if p.name != "CHANGELOG.md"]
    return top + sorted((root / "docs").rglob("*.md"))


def _line(text: str, pos: int) -> int:
    return text.count("\n", 0, pos) + 1


def _words(root: Path, page: Path) -> list[tuple[int, str]]:
    """(line, word) of every code span outside fences and of every ``sh`` block, split on blanks and ``=``."""
    text = page.read_text()
    out = []
    fences = list(_FENCE.finditer(text))
    for m in fences:
        if m.group(1) in ("sh", "bash", "console", "shell"):
            for k, ln in enumerate(m.group(2).splitlines()):
                base = _line(text, m.start(2)) + k
                out += [(base, w) for w in re.split(r"[\s=]+", ln.split(" #")[0]) if w]
    inside = lambda pos: any(f.start() <= pos < f.end() for f in fences)  # noqa: E731
    for m in _SPAN.finditer(text):
        if not inside(m.start()):
            out += [(_line(text, m.start()), w) for w in re.split(r"[\s=]+", m.group(1)) if w]
    return out


def _top_level(root: Path) -> set[str]:
    return {p.name for p in root.iterdir()} - MADE_BY_RUNS


def _is_template(path: str) -> bool:
    segs = path.strip("/").split("/")
    return any("<" in s or "{" in s or (_TEMPLATE_SEG.fullmatch(s) and s.split(".")[0] not in ("README", "CHANGELOG"))
               for s in segs)


def _exists(root: Path, path: str) -> bool:
    if "*" in path:
        return any(root.glob(path.strip("/")))
    return (root / path).exists()


def missing_paths(root: Path) -> list[Finding]:
    """Repository paths the pages name (code spans, ``sh`` blocks, links and images) that do not exist."""
    root = Path(root)
    top = _top_level(root)
    found = []
    for page in doc_pages(root, history=False):
        rel = str(page.relative_to(root))
        for line, word in _words(root, page):
            word = word.strip("\"'(),;:")
            if _BARE_MD.fullmatch(word):  # a markdown file named alone: at the top, in docs/ or beside the page
                if not any((d / word).exists() for d in (root, root / "docs", page.parent)):
                    found.append(Finding(rel, line, f"`{word}`: no such page in the repository"))
                continue
            m = _PATHLIKE.fullmatch(word)
            if not m or word.split("/")[0] not in top:
                continue
            if not _exists(root, word) and not _is_template(word):
                found.append(Finding(rel, line, f"`{word}`: no such file or folder in the repository"))
        text = page.read_text()
        for m in _LINK.finditer(text):
            target = m.group(1)
            if re.match(r"[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
                continue  # a URL or an anchor on this page
            path = target.split("#")[0]
            if path and not (page.parent / path).exists():
                found.append(Finding(rel, _line(text, m.start()), f"link to {target}: no such file"))
    return found


def _module_names(tree: ast.Module) -> dict[str, ast.AST | None]:
    """Names bound at a module's top level: their class node (to look inside), else None."""
    names: dict[str, ast.AST | None] = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            names[node.name] = node
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            names[node.name] = None
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            for t in node.targets if isinstance(node, ast.Assign) else [node.target]:
                for n in ast.walk(t):
                    if isinstance(n, ast.Name):
                        names[n.id] = None
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            for a in node.names:
                names[(a.asname or a.name).split(".")[0]] = None
        elif isinstance(node, (ast.If, ast.Try)):
            sub = ast.Module(body=[*node.body, *getattr(node, "orelse", [])], type_ignores=[])
            names.update(_module_names(sub))
    return names


def _class_names(cls: ast.ClassDef) -> set[str]:
    out = set()
    for node in cls.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            out.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out.add(node.target.id)
        elif isinstance(node, ast.Assign):
            out.update(n.id for t in node.targets for n in ast.walk(t) if isinstance(n, ast.Name))
    return out


def _resolve(root: Path, dotted: str) -> str | None:
    """None when ``dotted`` names a module, or a name in one, that exists; else what is missing."""
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        base = root.joinpath(*parts[:i])
        for f in (base.with_suffix(".py"), base / "__init__.py"):
            if f.is_file():
                rest = parts[i:]
                if not rest:
                    return None
                names = _module_names(ast.parse(f.read_text()))
                if rest[0] not in names:
                    if (base / rest[0]).is_dir() or (base / f"{rest[0]}.py").is_file():
                        return None  # a submodule
                    return f"{'.'.join(parts[:i])} has no {rest[0]!r}"
                node = names[rest[0]]
                if len(rest) > 1 and isinstance(node, ast.ClassDef) and rest[1] not in _class_names(node):
                    return f"{'.'.join(parts[:i + 1])} has no {rest[1]!r}"
                return None
    return f"no module {parts[0]}"


def missing_names(root: Path) -> list[Finding]:
    """Dotted Python names in code spans (``sitl.api.Vehicle``) that do not exist in the source."""
    root = Path(root)
    found = []
    for page in doc_pages(root, history=False):
        text = page.read_text()
        rel = str(page.relative_to(root))
        for m in _SPAN.finditer(text):
            d = _DOTTED.fullmatch(m.group(1).strip())
            if d and (why := _resolve(root, d.group(1))) is not None:
                found.append(Finding(rel, _line(text, m.start()), f"`{m.group(1)}`: {why}"))
    return found


def declared_defaults() -> dict[str, float]:
    """Every parameter a ground station sees, by name: its declared default."""
    from dataclasses import fields

    from controller.autopilot.settings import FlightSettings
    from controller.laws.backstepping import BacksteppingGains
    from controller.laws.se3 import SE3Gains
    from controller.laws.wang_su import WangSuGains
    from controller.params import param_table
    from sitl.physics.battery import BatterySettings

    out = {}
    for cls in (FlightSettings, BatterySettings, WangSuGains, SE3Gains, BacksteppingGains):
        defaults = {f.name: f.default for f in fields(cls)}
        out.update({s.name: float(defaults[s.field]) for s in param_table(cls)})
    return out


def wrong_defaults(root: Path) -> list[Finding]:
    """A parameter written as ``NAME`` (value ...) where the value is not its declared default."""
    root = Path(root)
    defaults = declared_defaults()
    found = []
    for page in doc_pages(root):
        text = page.read_text()
        for m in _DEFAULT.finditer(text):
            name, value = m.group(1), float(m.group(2))
            if name in defaults and value != defaults[name]:
                found.append(Finding(str(page.relative_to(root)), _line(text, m.start()),
                                     f"`{name}` ({m.group(2)}): its default is {defaults[name]:g}"))
    return found


def history_words(root: Path) -> list[Finding]:
    """Issue numbers and words about how the work was organised (:data:`FORBIDDEN`)."""
    root = Path(root)
    found = []
    for page in doc_pages(root):
        text = page.read_text()
        hits = [(m.start(), m.group(0), why) for pattern, why in FORBIDDEN for m in re.finditer(pattern, text, re.I)]
        found += [Finding(str(page.relative_to(root)), _line(text, pos), f"{word!r}: {why}")
                  for pos, word, why in sorted(hits)]
    return found


def check(root: Path) -> list[Finding]:
    """Every finding of every check."""
    return missing_paths(root) + missing_names(root) + wrong_defaults(root) + history_words(root)
