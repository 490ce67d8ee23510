"""``canrig new law NAME --plant P``: a folder with a law of your own that passes ``pytest`` at once.

:func:`new_law` writes, into a folder that must not exist yet::

    NAME/
      NAME.py                the law: a PD body for the plant, its gains in a Params dataclass
      config.toml            [run] law = "./NAME.py:Class", the gains in [controller.law]
      pyproject.toml         [tool.canrig] goldens = "tests/goldens" (canrig's pytest plugin)
      README.md, .gitignore
      tests/test_NAME.py     the law on its own, and a 3 s lockstep run that must settle
      tests/goldens/P-NAME/  a 2 s lockstep run of the law, recorded here (config.toml, trace,
                             metrics.json): the plugin replays it as a test

The golden is recorded by running the law (:func:`canrig.tools.replay.goldens.record`) with the new
folder as the working directory, as ``pytest`` replays it, and replayed once to check that it is
identical.
"""

from __future__ import annotations

import contextlib
import keyword
import os
import shutil
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from string import Template

from canrig.runtime.errors import CanrigError
from canrig.tools.scaffold import templates

__all__ = ["GOLDEN_DURATION_S", "PLANTS", "Scaffold", "ScaffoldError", "class_name", "new_law"]

#: The plants a law can be scaffolded for.
PLANTS = ("sea", "arm2")
#: Length of the golden run recorded into the new folder (s).
GOLDEN_DURATION_S = 2.0


class ScaffoldError(CanrigError, ValueError):
    """The scaffold cannot be written: a bad NAME, an existing folder (exit 2)."""

    exit_code = 2


@dataclass(frozen=True)
class Scaffold:
    """What :func:`new_law` wrote."""

    #: The new folder.
    folder: Path
    #: The law's class name.
    cls: str
    #: Every file written, relative to :attr:`folder`.
    files: tuple[str, ...]
    #: The golden's folder, relative to :attr:`folder`.
    golden: str
    #: The golden's replay, one line (``IDENTICAL: ...``).
    replay: str


def class_name(name: str) -> str:
    """``my_pd`` -> ``MyPd``."""
    return "".join(part[:1].upper() + part[1:] for part in name.split("_") if part) or "Law"


def _check_name(name: str) -> None:
    valid = "a lower-case Python module name such as my_pd (letters, digits, _; not starting with a digit)"
    if not (name.isidentifier() and name.isascii() and name == name.lower()) or keyword.iskeyword(name):
        raise ScaffoldError(f"law name {name!r}: must be {valid}")
    if name in sys.stdlib_module_names or name in ("canrig", "pytest", "conftest") or name.startswith("test"):
        raise ScaffoldError(
            f"law name {name!r}: the law's file {name}.py would shadow the module {name} (or be taken for a "
            f"test); choose another, {valid}"
        )


@contextlib.contextmanager
def _working_directory(path: Path) -> Iterator[None]:
    cwd = os.getcwd()
    os.chdir(path)
    try:
        yield
    finally:
        os.chdir(cwd)


def _write(folder: Path, name: str, plant: str, files: list[str]) -> str:
    """Write every file but the golden's; returns the golden's folder name."""
    import tomli_w

    from canrig.firmware_py.laws.registry import load_law
    from canrig.runtime.configfile import to_table

    cls = class_name(name)
    golden = f"{plant}-{name}"
    values = {
        "module": name,
        "cls": cls,
        "plant": plant,
        "golden": golden,
        "project": name.replace("_", "-"),
        "input_cls": templates.INPUTS[plant],
        "rest_check": templates.REST_CHECKS[plant],
    }

    def put(rel: str, template: str, **extra: str) -> None:
        path = folder / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(Template(template).substitute(values, **extra), encoding="utf-8")
        files.append(rel)

    put(f"{name}.py", templates.LAWS[plant])
    law = load_law(f"{folder / name}.py:{cls}")  # the gains of config.toml from its Params
    params = law.Params()  # type: ignore[attr-defined]  # the template defines it
    law_table = tomli_w.dumps({"controller": {"law": to_table(params)}}).strip()
    put("config.toml", templates.CONFIG, law_table=law_table)
    put("pyproject.toml", templates.PYPROJECT)
    put("README.md", templates.README)
    put(".gitignore", templates.GITIGNORE)
    put(f"tests/test_{name}.py", templates.TEST)
    # the golden: the project's configuration, shorter
    golden_config = (folder / "config.toml").read_text(encoding="utf-8")
    golden_config = golden_config.replace("duration_s = 3.0", f"duration_s = {GOLDEN_DURATION_S}")
    (folder / "tests" / "goldens" / golden).mkdir(parents=True)
    (folder / "tests" / "goldens" / golden / "config.toml").write_text(golden_config, encoding="utf-8")
    return golden


def new_law(name: str, plant: str, folder: Path | None = None) -> Scaffold:
    """Write the scaffold of the law *name* for *plant* into *folder* (default ``./NAME``).

    :raises ScaffoldError: *name* is not a module name, *plant* is not one of :data:`PLANTS`,
        *folder* exists, or the golden run did not replay identical (the folder is removed).
    :raises OSError: the folder cannot be written.
    """
    from canrig.tools.replay.goldens import check, record

    _check_name(name)
    if plant not in PLANTS:
        raise ScaffoldError(f"--plant {plant!r}: must be one of {', '.join(PLANTS)}")
    folder = Path(folder if folder is not None else name)
    if folder.exists() or folder.is_symlink():
        raise ScaffoldError(
            f"{folder}: already exists; canrig new law writes a new folder and overwrites nothing "
            "(give another --dir, or remove it)"
        )
    folder.mkdir(parents=True)
    files: list[str] = []
    try:
        golden = _write(folder, name, plant, files)
        golden_dir = folder / "tests" / "goldens" / golden
        with _working_directory(folder):  # ./NAME.py is read from the project's folder, as pytest does
            record(Path("tests") / "goldens" / golden)
            result = check(Path("tests") / "goldens" / golden)
        if not result.identical:
            raise ScaffoldError(f"{golden_dir}: the recorded golden does not replay identical:\n{result.text()}")
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)  # nothing half-written is left behind
        raise
    files += [f"tests/goldens/{golden}/{p.name}" for p in sorted(golden_dir.iterdir())]
    return Scaffold(
        folder=folder,
        cls=class_name(name),
        files=tuple(files),
        golden=f"tests/goldens/{golden}",
        replay=result.summary(),
    )
