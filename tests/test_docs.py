"""The documentation: the README's first commands, links that resolve, references the code makes into
docs/, and a meaning for every configuration key (docs/contributing.md, 'About these docs')."""

from __future__ import annotations

import dataclasses
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
CODE_FOLDERS = ("dbc", "firmware_py", "rig_sim", "runtime", "tools", "tests")


def test_readme_shows_make_demo_and_make_test_first():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    commands = [m.group(1) for m in re.finditer(r"^(make \w+)", text, flags=re.MULTILINE)]
    assert commands[:2] == ["make demo", "make test"]


def test_readme_is_short():
    assert len((ROOT / "README.md").read_text(encoding="utf-8").splitlines()) <= 150


@pytest.mark.parametrize("page", ["README.md", *sorted(str(p.relative_to(ROOT)) for p in DOCS.rglob("*.md"))])
def test_relative_links_resolve(page):
    path = ROOT / page
    if "_build" in path.parts:
        pytest.skip("build output")
    text = path.read_text(encoding="utf-8")
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue
        assert (path.parent / target.split("#")[0]).exists(), f"{page}: link to {target} does not resolve"


def _code_files():
    for folder in CODE_FOLDERS:
        yield from (ROOT / folder).rglob("*.py")


def test_code_points_at_no_document_outside_the_repository():
    """SPEC.md and the papers' texts are not shipped; the code refers to docs/ pages instead."""
    pattern = re.compile(r"SPEC\s*(§|section|\d)|shared/seeds|shared/SPEC")
    found = [
        f"{p.relative_to(ROOT)}:{n}"
        for p in _code_files()
        for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
        if pattern.search(line) and p.name != "test_docs.py"
    ]
    assert found == []


def test_every_ref_in_the_code_has_a_label_in_the_docs():
    labels = set()
    for page in DOCS.rglob("*.md"):
        labels.update(re.findall(r"^\(([\w-]+)\)=$", page.read_text(encoding="utf-8"), flags=re.MULTILINE))
    used = {}
    for p in _code_files():
        for label in re.findall(r":ref:`(?:[^`<]*<)?([\w-]+)>?`", p.read_text(encoding="utf-8")):
            used.setdefault(label, str(p.relative_to(ROOT)))
    assert used, "the code refers to no docs page at all"
    missing = {label: where for label, where in used.items() if label not in labels}
    assert missing == {}


def test_every_configuration_key_has_a_meaning():
    """The configuration reference is generated from the dataclasses: each field needs its #: comment."""
    pytest.importorskip("sphinx", reason="the docs extra (make docs) is not installed")
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        import canrig_config
    finally:
        sys.path.pop(0)
    tables = canrig_config.collect()
    names = {t.name for t in tables}
    assert {"run", "rig", "rig.sea", "rig.arm2", "controller", "controller.realtime", "controller.rise"} <= names
    missing = [
        f"[{t.name}] {f}"
        for t in tables
        for f in (field.name for field in dataclasses.fields(t.cls) if field.init)
        if not canrig_config.attr_docs(t.cls).get(f)
    ]
    assert missing == []


@pytest.mark.parametrize("page", ["README.md", "docs/getting-started.md"])
def test_the_first_runs_output_is_what_the_page_shows(page, tmp_path):
    """The 5 s lockstep run the README and the getting-started page print: its summary lines
    (frames, digest, figures) are what `canrig run --duration 5` prints today."""
    import contextlib
    import io

    from canrig.tools.cli.main import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["run", "--duration", "5", "--out", str(tmp_path / "run")]) == 0
    printed = out.getvalue().splitlines()
    shown = (ROOT / page).read_text(encoding="utf-8").splitlines()
    start = shown.index(printed[0])  # the block begins with the run's first line
    assert shown[start : start + 4] == printed[:4]
