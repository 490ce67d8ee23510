"""Plug-ins: a class named by a spec, from a file, a module or an entry point.

A *spec* names one class, in one of three forms:

``FILE.py:CLASS``
    a Python file (a path ending in ``.py``, relative to the working directory or absolute). The
    file is imported once per process under a module name derived from its resolved path
    (``canrig_plugin_<stem>_<hash>``), registered in :data:`sys.modules`, so dataclasses and
    pickling work and loading the file twice gives the same class.
``module:CLASS``
    an importable module (``mypkg.plants:Pendulum``); ``CLASS`` may be dotted (``Outer.Inner``).
``NAME``
    a name registered by an installed package in an entry-point *group* (``canrig.plants``,
    ``canrig.laws`` ...), as python-can finds its interfaces; canrig registers its own plug-ins
    the same way, in its ``pyproject.toml``.

Every failure is one :class:`~canrig.runtime.errors.PluginError` line naming the spec and what went
wrong (no such file, the import failed, no such class, not a class, a missing member).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from collections.abc import Iterable
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path

from canrig.runtime.errors import PluginError

__all__ = ["PluginError", "is_file_spec", "load", "names"]


#: Entry points per (group, sys.path): reading every installed distribution's metadata costs some
#: 7 ms a group, and a run resolves a dozen plug-ins (a law, a plant, a reference, the laws'
#: names for messages...). Looked up once per process and search path, as python-can reads its
#: interfaces' entry points once.
_GROUPS: dict[tuple[str, tuple[str, ...]], tuple[EntryPoint, ...]] = {}


def _group(group: str) -> tuple[EntryPoint, ...]:
    key = (group, tuple(sys.path))
    found = _GROUPS.get(key)
    if found is None:
        found = _GROUPS[key] = tuple(entry_points(group=group))
    return found


def names(group: str) -> list[str]:
    """The names registered in entry-point *group*, sorted."""
    return sorted({ep.name for ep in _group(group)})


def is_file_spec(spec: str) -> bool:
    """*spec* names a class in a Python file (``FILE.py:CLASS``)."""
    where, sep, _ = spec.rpartition(":")
    return bool(sep) and where.endswith(".py")


def load(spec: str, group: str, *, kind: str = "plug-in", members: Iterable[str] = ()) -> type:
    """The class *spec* names (see the module docstring for the three forms).

    :param spec: ``FILE.py:CLASS``, ``module:CLASS`` or a name in *group*.
    :param group: the entry-point group plain names are looked up in (``canrig.plants``).
    :param kind: what the class is, for messages (``"plant"``, ``"law"``).
    :param members: attributes the class must have (checked with :func:`hasattr`); the first one
        missing is named.
    :raises PluginError: one line naming *spec* and what went wrong.
    """
    where, sep, attr = spec.rpartition(":")
    if not sep:
        obj = _entry_point(spec, group, kind)
    elif not where or not attr:
        raise PluginError(f"{kind} {spec!r}: expected FILE.py:CLASS, module:CLASS or a name registered in {group}")
    else:
        module = _file_module(where, spec, kind) if where.endswith(".py") else _module(where, spec, kind)
        obj = module
        for part in attr.split("."):
            try:
                obj = getattr(obj, part)
            except AttributeError:
                raise PluginError(f"{kind} {spec!r}: {where} has no class {attr!r}") from None
    if not isinstance(obj, type):
        raise PluginError(f"{kind} {spec!r}: {obj!r} is not a class")
    for member in members:
        if not hasattr(obj, member):
            raise PluginError(f"{kind} {spec!r}: class {obj.__name__} has no {member!r} (the {kind} protocol needs it)")
    return obj


def _entry_point(name: str, group: str, kind: str) -> object:
    found = [ep for ep in _group(group) if ep.name == name]
    if not found:
        known = ", ".join(names(group)) or "none"
        raise PluginError(
            f"{kind} {name!r}: no such name in entry-point group {group} (registered: {known}; "
            "or give FILE.py:CLASS or module:CLASS)"
        )
    try:
        return found[0].load()
    except Exception as exc:  # whatever the package raises, one line naming it
        raise PluginError(f"{kind} {name!r}: loading entry point {found[0].value} failed: {_one_line(exc)}") from exc


def _module(name: str, spec: str, kind: str) -> object:
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name is not None and (name == exc.name or name.startswith(exc.name + ".")):
            raise PluginError(f"{kind} {spec!r}: no module named {exc.name!r}") from None
        raise PluginError(f"{kind} {spec!r}: importing {name} failed: {_one_line(exc)}") from exc
    except Exception as exc:  # the user's module may raise anything on import
        raise PluginError(f"{kind} {spec!r}: importing {name} failed: {_one_line(exc)}") from exc


def _file_module(file: str, spec: str, kind: str) -> object:
    path = Path(file).expanduser()
    try:
        resolved = path.resolve(strict=True)
    except (FileNotFoundError, RuntimeError):
        raise PluginError(f"{kind} {spec!r}: no file {file} (from {Path.cwd()})") from None
    if not resolved.is_file():
        raise PluginError(f"{kind} {spec!r}: {file} is not a file")
    digest = hashlib.sha1(str(resolved).encode()).hexdigest()[:12]
    stem = "".join(c if c.isalnum() else "_" for c in resolved.stem)
    name = f"canrig_plugin_{stem}_{digest}"
    if name in sys.modules:
        return sys.modules[name]
    module_spec = importlib.util.spec_from_file_location(name, resolved)
    if module_spec is None or module_spec.loader is None:  # pragma: no cover - a .py file always has one
        raise PluginError(f"{kind} {spec!r}: {file} cannot be imported")
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[name] = module
    try:
        module_spec.loader.exec_module(module)
    except Exception as exc:  # the user's file may raise anything on import
        del sys.modules[name]
        raise PluginError(f"{kind} {spec!r}: importing {file} failed: {_one_line(exc)}") from exc
    return module


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    if isinstance(exc, SyntaxError) and exc.lineno is not None:
        text = f"{exc.msg} (line {exc.lineno})"
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
