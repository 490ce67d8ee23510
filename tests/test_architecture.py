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
        "rig_sim/drive.py",
        "rig_sim/encoders.py",
    ]
    for rel in pure:
        p = ROOT / rel
        for f in [p] if p.is_file() else p.rglob("*.py"):
            text = f.read_text()
            assert "import time" not in text and "datetime" not in text, f
