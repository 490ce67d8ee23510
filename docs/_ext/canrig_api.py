"""``canrig-api`` directive: the API reference of a package, one ``automodule`` per module.

The modules are found at build time (``pkgutil.walk_packages``), so a module added to the code
appears in the reference without anyone editing a page. Each module documents only what it
defines: a name it imports from elsewhere (a package re-exporting its submodules' classes) is
documented where it is defined, so every cross-reference has exactly one target. Usage::

    ```{canrig-api} canrig.firmware_py
    ```
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from types import ModuleType
from typing import Any

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.application import Sphinx
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective

logger = logging.getLogger(__name__)


def modules_of(package: str) -> list[str]:
    """Dotted names of *package* and every module below it, sorted; private ones (``_x``) left out,
    and so is a folder ``pyproject.toml`` installs under another name (``tools/api`` is the package
    ``canrig``, not ``canrig.tools.api``: it is documented once, under the name it installs as)."""
    pkg = importlib.import_module(package)
    names = [package]
    aliases = _aliases()
    for info in pkgutil.walk_packages(pkg.__path__, prefix=package + "."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        if any(info.name == a or info.name.startswith(a + ".") for a in aliases):
            continue
        names.append(info.name)
    return sorted(names)


def _package_dirs() -> dict[str, str]:
    import tomllib
    from pathlib import Path

    pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
    return tomllib.loads(pyproject.read_text(encoding="utf-8"))["tool"]["setuptools"]["package-dir"]


def _aliases() -> set[str]:
    """Dotted names under which a mapped folder would also be found by walking its parent folder's
    package (``canrig.tools.api`` for ``"canrig" = "tools/api"``)."""
    mapping = _package_dirs()
    out = set()
    for folder in mapping.values():
        for parent, parent_folder in mapping.items():
            if folder != parent_folder and folder.startswith(parent_folder + "/"):
                out.add(parent + "." + folder[len(parent_folder) + 1 :].replace("/", "."))
    return out


def own_members(module: ModuleType) -> list[str]:
    """Public names *module* defines itself (its ``__all__`` if it has one), in that order."""
    names = list(getattr(module, "__all__", None) or [n for n in vars(module) if not n.startswith("_")])
    own = []
    for name in names:
        obj = getattr(module, name, None)
        if obj is None or inspect.ismodule(obj):
            continue
        defined_in = getattr(obj, "__module__", None) if (inspect.isclass(obj) or callable(obj)) else None
        if defined_in is not None and defined_in != module.__name__:
            continue
        if defined_in is None and not _data_defined_here(module, name):
            continue
        own.append(name)
    return own


def _data_defined_here(module: ModuleType, name: str) -> bool:
    """A module-level value (not a class or function) counts as *module*'s own unless a submodule
    of the same package holds the very same object (a package re-exporting a constant)."""
    obj = getattr(module, name)
    if not hasattr(module, "__path__"):
        return True
    for info in pkgutil.iter_modules(module.__path__, prefix=module.__name__ + "."):
        sub = importlib.import_module(info.name)
        if getattr(sub, name, None) is obj:
            return False
    return True


def top_packages() -> list[str]:
    """The ``canrig.<folder>`` packages ``pyproject.toml`` installs (``[tool.setuptools] packages``)."""
    import tomllib
    from pathlib import Path

    pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
    packages = tomllib.loads(pyproject.read_text(encoding="utf-8"))["tool"]["setuptools"]["packages"]
    return sorted({".".join(name.split(".")[:2]) for name in packages})


class CanrigApi(SphinxDirective):
    """Emit ``.. automodule::`` for every module of the package given as argument."""

    required_arguments = 1

    def run(self) -> list[nodes.Node]:
        package = self.arguments[0]
        self.env.canrig_api_packages = getattr(self.env, "canrig_api_packages", set()) | {package}  # type: ignore[attr-defined]
        lines: list[str] = []
        for name in modules_of(package):
            module = importlib.import_module(name)
            if getattr(module, "__file__", None):
                self.env.note_dependency(module.__file__)
            members = own_members(module)
            option = f":members: {', '.join(members)}" if members else ":no-members:"
            lines += [f"## `{name}`", "", "```{eval-rst}", f".. automodule:: {name}", f"   {option}", "```", ""]
        container = nodes.section()
        self.state.nested_parse(StringList(lines, source=f"<canrig-api {package}>"), 0, container, match_titles=True)
        return list(container.children)


def _check_coverage(app: Sphinx, env: Any) -> None:
    """Every package canrig installs has an API page (a new package gets a warning, which fails
    ``make docs``, until a page ``docs/api/<name>.md`` with its ``canrig-api`` directive exists)."""
    documented = getattr(env, "canrig_api_packages", set())
    for package in top_packages():
        if package not in documented:
            logger.warning(
                "package %s has no API page: add docs/api/%s.md with a canrig-api directive "
                "and list it in docs/api/index.md",
                package,
                package.split(".")[1],
            )


def _merge(app: Sphinx, env: Any, docnames: Any, other: Any) -> None:
    env.canrig_api_packages = getattr(env, "canrig_api_packages", set()) | getattr(other, "canrig_api_packages", set())


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_directive("canrig-api", CanrigApi)
    app.connect("env-check-consistency", _check_coverage)
    app.connect("env-merge-info", _merge)
    return {"parallel_read_safe": True, "parallel_write_safe": True, "version": "1"}
