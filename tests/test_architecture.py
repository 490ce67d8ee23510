"""The one hard rule: firmware and rig know each other only through the DBC."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def imported_modules(package: str) -> set[tuple[str, str]]:
    found = set()
    for path in (ROOT / package).rglob("*.py"):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                found.update((str(path.relative_to(ROOT)), a.name) for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module:
                found.add((str(path.relative_to(ROOT)), node.module))
    return found


@pytest.mark.parametrize(
    ("package", "forbidden"),
    [
        ("firmware_py", ("rig_sim", "tools")),
        ("rig_sim", ("firmware_py", "tools")),
        ("dbc", ("firmware_py", "rig_sim", "tools")),
        ("runtime", ("firmware_py", "rig_sim", "tools")),
    ],
)
def test_no_cross_imports(package, forbidden):
    bad = [(f, m) for f, m in imported_modules(package) if _package_of(m) in forbidden]
    assert bad == []


def _package_of(module: str) -> str:
    """``canrig.rig_sim.node`` -> ``rig_sim``; a bare ``rig_sim`` (the pre-namespace name) too."""
    parts = module.split(".")
    return parts[1] if parts[0] == "canrig" and len(parts) > 1 else parts[0]


def test_the_dbc_is_loaded_in_one_place():
    users = [
        p
        for p in ROOT.rglob("*.py")
        if not {".venv", "tests", "mutants"} & set(p.relative_to(ROOT).parts) and "load_file(" in p.read_text()
    ]
    assert [p.relative_to(ROOT).as_posix() for p in users] == ["dbc/__init__.py"]


def test_no_wall_clock_in_pure_modules():
    pure = [
        "firmware_py/laws",
        "firmware_py/plan",
        "firmware_py/estimate.py",
        "firmware_py/feedback.py",
        "firmware_py/limit.py",
        "firmware_py/apps",
        "rig_sim/plants",
        "rig_sim/integrate.py",
        "rig_sim/node.py",
        "rig_sim/world.py",
        "rig_sim/state.py",
        "rig_sim/pdosource.py",
        "rig_sim/nmt.py",
        "rig_sim/heartbeat.py",
        "rig_sim/pdoerrors.py",
        "rig_sim/faults.py",
        "rig_sim/drive.py",
        "rig_sim/encoders.py",
    ]
    for rel in pure:
        p = ROOT / rel
        for f in [p] if p.is_file() else p.rglob("*.py"):
            text = f.read_text()
            assert "import time" not in text and "datetime" not in text, f


# --- the layout (docs/contributing.md, "Layout" and "Architecture rules") ---------------------------

#: The folders that install as ``canrig.<folder>``.
INSTALLED = ("dbc", "firmware_py", "rig_sim", "runtime", "tools")

#: Which of tools' subpackages each may import (besides itself, firmware_py, rig_sim, dbc and
#: runtime). Lowest first: the trace, the buses, one run; then what is built on runs; then what
#: combines those; the command line on top. The entry points (``tools/<alias>.py`` and every
#: ``__main__.py``) start a command and may import any of it.
TOOLS_LAYERS: dict[str, set[str]] = {
    "trace": set(),
    "bus": {"trace"},
    "run": {"bus", "trace"},
    "drive": {"bus", "run", "trace"},
    "identify": {"bus", "run", "trace"},
    "measure": {"bus", "run", "trace"},
    "replay": {"bus", "run", "trace"},
    "sweep": {"bus", "run", "trace"},
    "monitor": {"bus", "run", "trace", "replay"},
    "bench": {"bus", "run", "trace", "sweep", "measure", "replay"},
    "report": {"bus", "run", "trace", "identify", "sweep"},
    "compare": {"bus", "run", "trace", "sweep"},
    "scaffold": {"bus", "run", "trace", "replay"},
    "api": {"bus", "run", "trace", "replay", "sweep", "compare"},
    "cli": {
        "bench",
        "bus",
        "compare",
        "drive",
        "identify",
        "measure",
        "monitor",
        "replay",
        "report",
        "run",
        "scaffold",
        "sweep",
        "trace",
    },
}

#: Import circles that another change cuts: listed so that this test holds the line everywhere
#: else, and checked to be still there, so that the entry goes when the circle does. None now.
KNOWN_CIRCLES: set[frozenset[str]] = set()

#: Modules over the size limit that another change of issue 20 splits; checked to be still over.
KNOWN_LONG: set[str] = set()

MAX_LINES = 400


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    name = ".".join(("canrig", *parts))
    return name.removesuffix(".__init__")


def _installed_modules() -> dict[str, Path]:
    return {_module_name(p): p for top in INSTALLED for p in (ROOT / top).rglob("*.py")}


def import_graph() -> dict[str, set[str]]:
    """canrig's modules and the canrig modules each imports, by name.

    Every import counts: module level, inside ``if TYPE_CHECKING:`` and inside functions. The rule
    for a function-level (lazy) import: it is there to keep a command's start-up fast (``canrig
    --help`` imports no numpy), never to break a circle -- a lazy import that closes a circle is
    still a circle (the two modules still need each other), so it is counted here like any other.
    ``from package import name`` counts as importing the module ``package.name`` when there is
    one, else the package.
    """
    modules = _installed_modules()
    graph: dict[str, set[str]] = {m: set() for m in modules}

    def owner(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join([*up, base] if base else up)
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
            for t in targets:
                found = owner(t)
                if found is not None and found != name:
                    graph[name].add(found)
    return graph


def import_circles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected components of more than one module (Tarjan, iteratively)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles: list[frozenset[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = set()
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.add(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        circles.append(frozenset(comp))
    return circles


def test_the_circle_finder_finds_a_circle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert import_circles(graph) == [frozenset({"a", "b", "c"})]
    assert import_circles({"a": {"b"}, "b": set()}) == []


def test_no_import_circle():
    circles = import_circles(import_graph())
    assert [sorted(c) for c in circles if c not in KNOWN_CIRCLES] == []
    assert set(circles) >= KNOWN_CIRCLES, "a known circle was cut: remove it from KNOWN_CIRCLES"


def test_tools_subpackages_import_only_below_them():
    bad = []
    for name, targets in import_graph().items():
        parts = name.split(".")
        if parts[1] != "tools" or len(parts) < 4 or parts[-1] == "__main__":
            continue  # the tools package, its entry points (aliases, __main__) start commands
        room = parts[2]
        for t in targets:
            tp = t.split(".")
            if tp[1] == "tools" and len(tp) > 2 and tp[2] != room and tp[2] not in TOOLS_LAYERS[room]:
                bad.append((name, t))
    assert sorted(bad) == []
    rooms = {p.name for p in (ROOT / "tools").iterdir() if (p / "__init__.py").is_file()}
    assert rooms == set(TOOLS_LAYERS), "a new subpackage of tools/ needs its row in TOOLS_LAYERS"


def test_no_module_over_400_lines_in_the_installed_package():
    long = {
        p.relative_to(ROOT).as_posix(): n
        for top in INSTALLED
        for p in (ROOT / top).rglob("*.py")
        if (n := len(p.read_text().splitlines())) > MAX_LINES
    }
    assert {f: n for f, n in long.items() if f not in KNOWN_LONG} == {}
    assert set(long) >= KNOWN_LONG, "a known long module was split: remove it from KNOWN_LONG"


def test_the_installed_package_never_looks_for_the_repository():
    """An installed wheel has no repository around it: nothing in the package climbs out of itself
    to find ``tests/``, ``docs/`` or ``pyproject.toml`` (development tools live in tests/)."""
    bad = [
        p.relative_to(ROOT).as_posix()
        for top in INSTALLED
        for p in (ROOT / top).rglob("*.py")
        if "parent.parent" in p.read_text() or "parents[" in p.read_text()
    ]
    # the scaffold's templates are the text of a user's project files (their tests find their own
    # project root), not code of the installed package
    assert bad == ["tools/scaffold/templates.py"]
