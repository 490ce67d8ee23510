"""Where a law named by a spec comes from: one registry, the entry-point group ``canrig.laws``.

:func:`load_law` resolves every spec (:mod:`canrig.runtime.plugins`: ``FILE.py:CLASS``,
``MODULE:CLASS`` or a registered name). canrig's own laws are registered by its ``pyproject.toml``
like any installed package's, so the papers' laws take the same path as a user's.

Two ways for a law class to declare its parameters (:func:`law_tables`):

- ``Params`` (the public protocol, :mod:`canrig.firmware_py.laws.protocol`): one dataclass, bound
  from ``[controller.law]``; the law is built as ``cls(params, period_s)``;
- ``tables`` (canrig's own laws, which keep the papers' table names): a mapping from table name to
  dataclass, each bound from ``[controller.<name>]``; the law is built as
  ``cls(tables, period_s, model)`` with *model* the plant's ``[controller.<plant>]`` table (the
  controller's model: stiffness, gravity, inertias).
"""

from __future__ import annotations

import dataclasses
import hashlib
import sys
from pathlib import Path
from typing import Any

from canrig.runtime.plugins import PluginError, load, names

__all__ = [
    "LAW_GROUP",
    "LAW_TABLE",
    "build_law",
    "law_plants",
    "law_tables",
    "laws_for",
    "load_law",
    "named_law",
    "source_file",
    "source_sha256",
]

#: The entry-point group of law names.
LAW_GROUP = "canrig.laws"
#: The configuration table of a plug-in law's ``Params``: ``[controller.law]``.
LAW_TABLE = "law"


def load_law(spec: str) -> type:
    """The law class *spec* names.

    :raises PluginError: one line naming the spec (see :func:`canrig.runtime.plugins.load`), or
        that the class has no ``update`` method or an invalid ``Params``.
    """
    cls = load(spec, LAW_GROUP, kind="law", members=("update", "reset"))
    if not hasattr(cls, "tables"):
        params = getattr(cls, "Params", None)
        if params is not None and not (isinstance(params, type) and dataclasses.is_dataclass(params)):
            raise PluginError(f"law {spec!r}: {cls.__name__}.Params must be a dataclass or None")
    return cls


def law_plants(cls: type) -> tuple[str, ...] | None:
    """The plants *cls* is written for (``None``: it does not say)."""
    plants = getattr(cls, "plants", None)
    return None if plants is None else tuple(plants)


def law_tables(cls: type) -> dict[str, type]:
    """``[controller.<name>]`` table -> dataclass the law reads (empty for ``Params = None``)."""
    tables = getattr(cls, "tables", None)
    if tables is not None:
        return dict(tables)
    params = getattr(cls, "Params", None)
    return {} if params is None else {LAW_TABLE: params}


def build_law(cls: type, tables: dict[str, Any], period_s: float, model: Any) -> Any:
    """An instance of law *cls* from its bound tables (see the module docstring)."""
    if hasattr(cls, "tables"):
        return cls(tables, period_s, model)
    return cls(tables.get(LAW_TABLE), period_s)


def laws_for(plant: str) -> tuple[str, ...]:
    """The registered law names for *plant* (those whose ``plants`` include it, or that name
    none), sorted; a law that fails to load is left out (naming it as a spec shows why)."""
    out = []
    for name in names(LAW_GROUP):
        try:
            cls = load(name, LAW_GROUP, kind="law")
        except PluginError:
            continue
        plants = law_plants(cls)
        if plants is None or plant in plants:
            out.append(name)
    return tuple(out)


def source_file(cls: type) -> Path | None:
    """The file that defines *cls* (``None`` for a class without one)."""
    module = sys.modules.get(cls.__module__)
    file = getattr(module, "__file__", None)
    return Path(file) if file else None


def source_sha256(cls: type) -> str:
    """SHA-256 (hex) of the source file defining *cls*; ``""`` when it has none."""
    path = source_file(cls)
    if path is None or not path.is_file():
        return ""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def named_law(law: str | type, name: str | None = None) -> tuple[type, str]:
    """The law class of *law* (a spec, loaded, or the class itself) and how the run names it in
    messages and faults: *name*, else the spec, else ``module:QualName``.

    :raises PluginError: the spec names no law.
    """
    law_cls = load_law(law) if isinstance(law, str) else law
    return law_cls, name or (law if isinstance(law, str) else f"{law_cls.__module__}:{law_cls.__qualname__}")
