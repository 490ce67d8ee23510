"""Configuration files: TOML tables bound to frozen dataclasses, with errors that name the place.

Both ends read the same ``config.toml`` (each its own tables), so the reading rules live here,
once. A parameter dataclass validates itself in ``__post_init__`` by raising :class:`ParamError`;
:func:`bind` turns that, unknown keys and wrong types into a :class:`ConfigError` naming file,
line, key, value and the condition that failed.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
import types
import typing
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

from canrig.runtime.errors import CanrigError

__all__ = [
    "ConfigError",
    "ParamError",
    "bind",
    "is_positive_number",
    "locate",
    "read_toml",
    "require",
    "run_value",
    "to_table",
]

T = TypeVar("T")


class ParamError(CanrigError, ValueError):
    """A parameter value breaks a condition; raised by parameter dataclasses.

    :param key: the field name.
    :param value: the offending value.
    :param condition: what would be valid, e.g. ``"must be > 0.5 (eq. 32 of Yin 2018)"``.
    """

    exit_code = 2

    def __init__(self, key: str, value: object, condition: str) -> None:
        super().__init__(f"{key} = {value!r}: {condition}")
        self.key = key
        self.value = value
        self.condition = condition


def require(ok: bool, key: str, value: object, condition: str) -> None:
    """Raise :class:`ParamError` unless *ok*."""
    if not ok:
        raise ParamError(key, value, condition)


class ConfigError(CanrigError, ValueError):
    """A configuration file or value is invalid.

    The string form is one line: ``file:line: key = value: what would be valid``.
    """

    exit_code = 2

    def __init__(
        self,
        message: str,
        *,
        file: str | Path | None = None,
        line: int | None = None,
        key: str | None = None,
    ) -> None:
        self.file = str(file) if file is not None else None
        self.line = line
        self.key = key
        self.message = message
        where = ""
        if self.file:
            where = self.file + (f":{line}" if line else "") + ": "
        super().__init__(where + message)


def read_toml(path: str | Path) -> tuple[dict[str, Any], str]:
    """Read a TOML file.

    :returns: the parsed document and its source text (for :func:`locate`).
    :raises ConfigError: if the file is missing, unreadable or not valid TOML (with its line).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("file not found", file=p) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read: {exc}", file=p) from None
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"at line (\d+)", str(exc))
        raise ConfigError(f"not valid TOML: {exc}", file=p, line=int(m.group(1)) if m else None) from None


_HEADER = re.compile(r"^\s*\[\s*([A-Za-z0-9_.\-\"' ]+?)\s*\]\s*(#.*)?$")


def locate(source: str | None, table: str, key: str | None = None) -> int | None:
    """Line number (1-based) of ``key = ...`` inside ``[table]`` of *source*, or of the header.

    Returns ``None`` when it cannot be found (e.g. the value came from the command line).
    """
    if not source:
        return None
    current = ""
    header_line = None
    key_re = re.compile(rf"^\s*{re.escape(key)}\s*=") if key else None
    for n, line in enumerate(source.splitlines(), start=1):
        m = _HEADER.match(line)
        if m:
            current = m.group(1).replace('"', "").replace("'", "").replace(" ", "")
            if current == table and header_line is None:
                header_line = n
            continue
        if key_re and current == table and key_re.match(line):
            return n
    return header_line


def _type_ok(value: Any, hint: Any) -> tuple[bool, Any]:
    """Check *value* against a field type; returns (ok, possibly converted value)."""
    origin = typing.get_origin(hint)
    if hint is bool:
        return isinstance(value, bool), value
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool), value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return False, value
        return math.isfinite(float(value)), float(value)
    if hint is str:
        return isinstance(value, str), value
    if origin is typing.Literal:
        return value in typing.get_args(hint), value
    if origin in (tuple, list):
        args = typing.get_args(hint)
        if not isinstance(value, (list, tuple)):
            return False, value
        inner = args[0] if args else Any
        out = []
        for item in value:
            ok, conv = _type_ok(item, inner) if inner is not Any else (True, item)
            if not ok:
                return False, value
            out.append(conv)
        return True, tuple(out)
    if origin in (typing.Union, types.UnionType):
        for arg in typing.get_args(hint):
            if arg is type(None) and value is None:
                return True, value
            ok, conv = _type_ok(value, arg)
            if ok:
                return True, conv
        return False, value
    return True, value


def _type_name(hint: Any) -> str:
    origin = typing.get_origin(hint)
    if origin is typing.Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(hint))
    if origin in (tuple, list):
        args = typing.get_args(hint)
        return f"a list of {_type_name(args[0]) if args else 'values'}"
    if hint is float:
        return "a finite number"
    if hint is int:
        return "an integer"
    if hint is bool:
        return "true or false"
    if hint is str:
        return "a string"
    return str(hint)


def bind(
    cls: type[T],
    table: Mapping[str, Any] | None,
    *,
    name: str,
    file: str | Path | None = None,
    source: str | None = None,
) -> T:
    """Build dataclass *cls* from TOML *table*; missing keys take the field defaults.

    :param name: dotted table name, for messages (``"controller.rise"``).
    :param file: file the table came from (``None``: defaults or command line).
    :param source: that file's text, to find line numbers.
    :raises ConfigError: on an unknown key, a wrong type, or a :class:`ParamError` from the class.
    """
    table = dict(table or {})
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}  # type: ignore[arg-type]  # T is a dataclass
    kwargs: dict[str, Any] = {}
    for key, value in table.items():
        if key not in fields:
            valid = ", ".join(sorted(fields)) or "(none)"
            raise ConfigError(
                f"unknown key {name}.{key} (valid keys of [{name}]: {valid})",
                file=file,
                line=locate(source, name, key),
                key=f"{name}.{key}",
            )
        hint = hints[key]
        ok, conv = _type_ok(value, hint)
        if not ok:
            raise ConfigError(
                f"{name}.{key} = {value!r}: must be {_type_name(hint)}",
                file=file,
                line=locate(source, name, key),
                key=f"{name}.{key}",
            )
        kwargs[key] = conv
    try:
        return cls(**kwargs)
    except ParamError as exc:
        raise ConfigError(
            f"{name}.{exc.key} = {exc.value!r}: {exc.condition}",
            file=file if exc.key in table else None,
            line=locate(source, name, exc.key) if exc.key in table else None,
            key=f"{name}.{exc.key}",
        ) from None


def to_table(obj: Any) -> dict[str, Any]:
    """A parameter dataclass as a TOML-ready table (tuples become lists)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        out[f.name] = list(value) if isinstance(value, tuple) else value
    return out


def is_positive_number(value: Any) -> bool:
    """An int or a float (not a bool) greater than 0."""
    return not isinstance(value, bool) and isinstance(value, (int, float)) and value > 0


def run_value(
    run: Mapping[str, Any],
    key: str,
    default: Any,
    valid: Callable[[Any], bool],
    must: str,
    *,
    file: str | Path | None,
    source: str | None,
) -> Any:
    """``[run] KEY`` of a configuration (*default* when absent), checked with *valid*: the keys of
    ``[run]`` that both nodes read (``plant``, ``rate_hz``) are checked alike on both sides.

    :param must: what a valid value is, for the message (``must be a number > 0``).
    :raises ConfigError: ``run.KEY = VALUE: MUST``, naming *file*, the line in *source* and the key.
    """
    value = run.get(key, default)
    if not valid(value):
        raise ConfigError(
            f"run.{key} = {value!r}: {must}", file=file, line=locate(source, "run", key), key=f"run.{key}"
        )
    return value
