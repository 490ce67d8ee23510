"""``canrig-config`` directive: the configuration reference, generated from the parameter dataclasses.

Every table of ``config.toml`` is bound to a frozen dataclass (``bind`` / ``to_table`` in the
configuration-file module). This directive finds the tables the way a run does: it resolves the
default configuration of every (plant, law) with :func:`canrig.tools.run.config.resolve` and takes
the dataclass behind each part of the result (``[run]``, ``[rig]``, ``[rig.<plant>]``,
``[controller]``, ``[controller.realtime]``, ``[controller.drive]``, ``[controller.<plant>]`` and
each law's tables). For
every key it prints the type (from the type hints), the default (the field's default, as TOML),
the unit (from the unit in the field's name: ``_nm_per_rad`` is Nm/rad, ``_s`` seconds, ...) and
the meaning (the field's ``#:`` comment). Where a default run writes a different value into its
effective ``config.toml`` (``[rig] substeps = 0`` means "the plant's own", and the run records the
number it used), that is said too. Nothing here is typed by hand, so the page cannot drift from
the code. Usage::

    ```{canrig-config}
    ```
"""

from __future__ import annotations

import dataclasses
import inspect
import re
import sys
import types
import typing
from typing import Any

import tomli_w
from docutils import nodes
from docutils.statemachine import StringList
from sphinx.application import Sphinx
from sphinx.pycode import ModuleAnalyzer
from sphinx.util.docutils import SphinxDirective

#: Unit suffixes of field names, longest first (the project names fields with their units).
UNITS: tuple[tuple[str, str], ...] = (
    ("_nm_s_per_rad", "Nm s/rad"),
    ("_nm_per_a", "Nm/A"),
    ("_a_per_s", "A/s"),
    ("_nm_per_rad", "Nm/rad"),
    ("_rad_per_s", "rad/s"),
    ("_rad_s", "rad/s"),
    ("_kg_m2", "kg m²"),
    ("_per_s3", "1/s³"),
    ("_counts", "counts"),
    ("_per_rev", "counts/turn"),
    ("_syncs", "SYNC periods"),
    ("_periods", "SYNC periods"),
    ("_pct", "%"),
    ("_nm", "Nm"),
    ("_a", "A"),
    ("_rad", "rad"),
    ("_deg", "°"),
    ("_hz", "Hz"),
    ("_us", "µs"),
    ("_s", "s"),
)


def unit_of(name: str) -> str:
    """The unit a field's name carries, or ``"—"`` when it carries none."""
    for suffix, unit in UNITS:
        if name.endswith(suffix):
            return unit
    return "—"


def type_name(hint: Any) -> str:
    """A TOML-minded name of a field's type."""
    origin = typing.get_origin(hint)
    if hint is bool:
        return "boolean"
    if hint is int:
        return "integer"
    if hint is float:
        return "number"
    if hint is str:
        return "string"
    if origin is typing.Literal:
        return " \\| ".join(f'`"{a}"`' for a in typing.get_args(hint))
    if origin in (tuple, list):
        args = [a for a in typing.get_args(hint) if a is not Ellipsis]
        return f"list of {type_name(args[0])}" if args else "list"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(type_name(a) for a in typing.get_args(hint) if a is not type(None))
    return getattr(hint, "__name__", str(hint))


def toml_value(value: Any) -> str:
    """*value* as it is written in a TOML file."""
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return tomli_w.dumps({"x": value}).strip().split("=", 1)[1].strip()


def field_default(field: dataclasses.Field) -> Any:
    if field.default is not dataclasses.MISSING:
        return field.default
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return dataclasses.MISSING


def roles_to_myst(text: str, module: str) -> str:
    """reST roles (``:mod:`x```) as MyST roles (``{mod}`x```), a bare name qualified with *module*
    (where the comment was written); reST literals stay code spans."""

    def role(m: re.Match[str]) -> str:
        name, target = m.group(1), m.group(2)
        if "." not in target and name in ("data", "class", "func", "exc", "attr"):
            target = f"~{module}.{target}"
        return f"{{{name}}}`{target}`"

    return re.sub(r":([a-z]+(?::[a-z]+)?):`([^`]+)`", role, text)


def cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def class_summary(cls: type) -> str:
    """The dataclass's own docstring (not the signature dataclasses puts there when it has none)."""
    doc = inspect.getdoc(cls) or ""
    if doc.startswith(cls.__name__ + "("):
        return ""
    return doc


def attr_docs(cls: type) -> dict[str, str]:
    """The ``#:`` comments of the class's fields, by field name."""
    analyzer = ModuleAnalyzer.for_module(cls.__module__)
    found = analyzer.find_attr_docs()
    out = {}
    for (scope, name), lines in found.items():
        if scope == cls.__qualname__:
            out[name] = " ".join(line.strip() for line in lines if line.strip())
    return out


@dataclasses.dataclass
class Table:
    """One ``[table]`` of the configuration and what a default run of each (plant, law) writes."""

    name: str
    cls: type
    readers: list[tuple[str, str]] = dataclasses.field(default_factory=list)
    written: dict[str, dict[tuple[str, str], Any]] = dataclasses.field(default_factory=dict)


def collect() -> list[Table]:
    """Every table of the configuration, in the order a ``config.toml`` holds them."""
    from canrig.firmware_py.apps import APPS
    from canrig.firmware_py.laws.registry import laws_for
    from canrig.tools.run.config import resolve

    tables: dict[str, Table] = {}
    for plant in APPS:
        for law in laws_for(plant):
            r = resolve(None, {"plant": plant, "law": law})
            parts: dict[str, Any] = {
                "run": r.run,
                "rig": r.rig.rig,
                f"rig.{plant}": r.rig.plant_params,
                "rig.power": r.rig.power,
                "controller": r.controller.controller,
                "controller.realtime": r.controller.realtime,
                "controller.drive": r.controller.drive,
                f"controller.{plant}": r.controller.task,
            }
            parts.update({f"controller.{name}": obj for name, obj in r.controller.tables.items()})
            for name, obj in parts.items():
                table = tables.setdefault(name, Table(name, type(obj)))
                table.readers.append((plant, law))
                doc: Any = r.doc
                for part in name.split("."):
                    doc = doc.get(part, {})  # [rig.power] is written only when it overrides the stock drives
                for key, value in doc.items():
                    if not isinstance(value, dict):
                        table.written.setdefault(key, {})[(plant, law)] = value
    return list(tables.values())


def readers_text(table: Table, all_pairs: int) -> str:
    if len(table.readers) == all_pairs:
        return "Read by every run."
    plants: dict[str, list[str]] = {}
    for plant, law in table.readers:
        plants.setdefault(plant, []).append(law)
    from canrig.firmware_py.laws.registry import laws_for

    parts = []
    for plant, laws in plants.items():
        if len(laws) == len(laws_for(plant)):
            parts.append(f"plant `{plant}` (every law)")
        else:
            parts.append(f"plant `{plant}`, law " + ", ".join(f"`{law}`" for law in laws))
    return "Read by runs of " + "; ".join(parts) + "."


#: Keys each resolved run sets itself (the directive resolves one run per plant and law).
SET_BY_US = {("run", "plant"), ("run", "law")}


def written_note(table: Table, key: str, default: Any) -> str:
    """What default runs write for *key* when it is not the field's default."""
    values = table.written.get(key, {})
    if (table.name, key) in SET_BY_US:
        return ""
    if default is dataclasses.MISSING or all(
        v == (list(default) if isinstance(default, tuple) else default) for v in values.values()
    ):
        return ""
    by_value: dict[str, list[str]] = {}
    for (plant, _law), value in values.items():
        by_value.setdefault(toml_value(value), [])
        if plant not in by_value[toml_value(value)]:
            by_value[toml_value(value)].append(plant)
    return (
        " A default run writes "
        + ", ".join(f"`{v}` ({', '.join(plants)})" for v, plants in by_value.items())
        + " into its `config.toml`."
    )


def render(tables: list[Table]) -> list[str]:
    all_pairs = max(len(t.readers) for t in tables)
    lines: list[str] = []
    for table in tables:
        cls = table.cls
        label = "config-" + table.name.replace(".", "-").replace("_", "-")
        hints = typing.get_type_hints(cls)
        docs = attr_docs(cls)
        lines += [f"({label})=", f"### `[{table.name}]`", ""]
        summary = class_summary(cls)
        if summary:
            lines += [roles_to_myst(summary, cls.__module__), ""]
        lines += [
            f"{readers_text(table, all_pairs)} Dataclass {{py:class}}`~{cls.__module__}.{cls.__qualname__}`.",
            "",
            "| key | type | default | unit | meaning |",
            "|---|---|---|---|---|",
        ]
        for field in dataclasses.fields(cls):
            if not field.init:
                continue
            default = field_default(field)
            shown = "(required)" if default is dataclasses.MISSING else f"`{toml_value(default)}`"
            meaning = roles_to_myst(docs.get(field.name, ""), cls.__module__) + written_note(table, field.name, default)
            lines.append(
                f"| `{field.name}` | {type_name(hints[field.name])} | {cell(shown)} | {unit_of(field.name)} "
                f"| {cell(meaning.strip()) or '—'} |"
            )
        lines.append("")
    return lines


class CanrigConfig(SphinxDirective):
    """Render every configuration table as a section with a table of its keys."""

    def run(self) -> list[nodes.Node]:
        tables = collect()
        for table in tables:
            module = sys.modules[table.cls.__module__]
            if getattr(module, "__file__", None):
                self.env.note_dependency(module.__file__)
        container = nodes.section()
        text = StringList(render(tables), source="<canrig-config>")
        self.state.nested_parse(text, 0, container, match_titles=True)
        return list(container.children)


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_directive("canrig-config", CanrigConfig)
    return {"parallel_read_safe": True, "parallel_write_safe": True, "version": "1"}
