"""Plants the rig can simulate, by spec: a name in the entry-point group ``canrig.plants`` (canrig's
own ``sea`` and ``arm2`` are registered there by its ``pyproject.toml``), ``FILE.py:CLASS`` or
``module:CLASS``. Every plant satisfies :class:`~canrig.rig_sim.plants.protocol.Plant`; this
module loads it and checks it against that contract.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path
from typing import Any

from canrig.dbc import message
from canrig.dbc.canopen import DRIVE_NODE_IDS, FEEDBACK_LAYOUTS, names_for_node
from canrig.dbc.schedule import plant_messages
from canrig.rig_sim.plants.protocol import CLASS_MEMBERS, FEEDBACK_ROLES, Plant
from canrig.runtime.errors import PluginError
from canrig.runtime.plugins import is_file_spec, load, names

__all__ = ["GROUP", "default_substeps", "make_plant", "param_tables", "params_class", "plant_class", "plant_names"]

#: The entry-point group plant names are registered in.
GROUP = "canrig.plants"

_loaded: dict[tuple[str, str], type[Plant]] = {}


@functools.cache
def plant_names() -> list[str]:
    """Every registered plant name (``sea``, ``arm2`` and those of installed packages; read once)."""
    return names(GROUP)


def plant_class(spec: str) -> type[Plant]:
    """The plant class *spec* names, checked against the plant protocol (cached per spec).

    :raises PluginError: one line naming *spec* and what is missing or wrong.
    """
    key = (spec, str(Path.cwd()) if is_file_spec(spec) else "")
    cls = _loaded.get(key)
    if cls is None:
        cls = load(spec, GROUP, kind="plant", members=CLASS_MEMBERS)
        _check_class(cls, spec)
        _loaded[key] = cls
    return cls


def params_class(spec: str) -> type[Any] | None:
    """The parameter dataclass of plant *spec* (``None``: it takes none).

    :raises PluginError: as :func:`plant_class`.
    """
    cls: Any = plant_class(spec)  # the protocol's properties are class attributes of a plant
    params: type[Any] | None = cls.Params
    return params


def param_tables(spec: str) -> tuple[str, ...]:
    """The names of the ``[rig.*]`` table plant *spec*'s parameters come from: ``plant`` for any
    plant, and the registered name for a plant named so (``sea`` -> ``[rig.sea]`` too)."""
    return ("plant",) if ":" in spec else ("plant", spec)


def make_plant(spec: str, params: Any = None) -> Plant:
    """Plant *spec* with *params* (its ``Params()`` defaults if ``None``), checked against the
    protocol's instance members.

    :raises PluginError: if the class or the built plant breaks the protocol (names the member).
    """
    cls = plant_class(spec)
    pcls = params_class(spec)
    if params is None and pcls is not None:
        params = pcls()
    try:
        plant = cls(params)
    except PluginError:
        raise
    except Exception as exc:  # a user's plant may raise anything: one line naming it
        raise PluginError(f"plant {spec!r}: {cls.__name__}(params) raised {type(exc).__name__}: {exc}") from exc
    _check_plant(plant, spec)
    return plant


def default_substeps(spec: str, period_s: float) -> int:
    """RK4 sub-steps per SYNC period that keep plant *spec*'s step at or below its ``max_step_s``."""
    cls: Any = plant_class(spec)
    max_step_s: float = cls.max_step_s
    return max(1, math.ceil(period_s / max_step_s - 1e-9))


def _wrong(spec: str, what: str) -> PluginError:
    return PluginError(f"plant {spec!r}: {what}")


def _check_class(cls: type[Any], spec: str) -> None:
    params = cls.Params
    frozen = isinstance(params, type) and dataclasses.is_dataclass(params) and params.__dataclass_params__.frozen  # type: ignore[attr-defined]
    if params is not None and not frozen:
        raise _wrong(spec, f"{cls.__name__}.Params = {params!r}: must be a frozen dataclass or None")
    nodes = cls.node_ids
    if (
        not isinstance(nodes, tuple)
        or not nodes
        or len(set(nodes)) != len(nodes)
        or any(n not in DRIVE_NODE_IDS for n in nodes)
    ):
        raise _wrong(
            spec, f"{cls.__name__}.node_ids = {nodes!r}: must be a tuple of distinct drive nodes of {DRIVE_NODE_IDS}"
        )
    if cls.feedback_role not in FEEDBACK_ROLES:
        raise _wrong(
            spec, f"{cls.__name__}.feedback_role = {cls.feedback_role!r}: must be one of {', '.join(FEEDBACK_ROLES)}"
        )
    layout = FEEDBACK_LAYOUTS[cls.feedback_role]
    carried = {m.name for m in plant_messages(layout)}
    drives = tuple(n for n in DRIVE_NODE_IDS if names_for_node(n)[cls.feedback_role] in carried)
    if nodes != drives:
        raise _wrong(
            spec,
            f"{cls.__name__}.node_ids = {nodes!r}: feedback_role {cls.feedback_role!r} is served on the DBC's "
            f"{layout!r} bus layout, whose drives are nodes {drives!r}",
        )
    step = cls.max_step_s
    if isinstance(step, bool) or not isinstance(step, (int, float)) or not step > 0:
        raise _wrong(spec, f"{cls.__name__}.max_step_s = {step!r}: must be a number > 0 (s)")
    for method in ("initial_state", "derivatives", "sensor_angles"):
        if not callable(getattr(cls, method)):
            raise _wrong(spec, f"{cls.__name__}.{method} is not a method")


def _bits(role: str, signal: int) -> int:
    """Width of the counts signal number *signal* of *role*'s frame (node 1; both nodes agree)."""
    sig = message(names_for_node(1)[role]).signals[signal]
    return int(sig.length)


def _check_plant(plant: Any, spec: str) -> None:
    cls = type(plant).__name__
    nodes = type(plant).node_ids
    role = type(plant).feedback_role
    encoders = getattr(plant, "encoders", None)
    per_node = (1, 2) if role == "encoders" else (1,)
    if not isinstance(encoders, tuple) or len(encoders) != len(nodes):
        raise _wrong(spec, f"{cls}.encoders must be a tuple with one tuple of encoders per node {nodes}")
    for n, encs in zip(nodes, encoders):
        if not isinstance(encs, tuple) or len(encs) not in per_node:
            raise _wrong(
                spec, f"{cls}.encoders of node {n}: {role} reports {' or '.join(map(str, per_node))} encoder(s)"
            )
        for i, enc in enumerate(encs):
            cpr = getattr(enc, "counts_per_rev", None)
            if not callable(getattr(enc, "counts", None)) or not isinstance(cpr, int) or cpr <= 0:
                raise _wrong(spec, f"{cls}.encoders of node {n}: {enc!r} has no counts() or counts_per_rev > 0")
            single_turn = role == "joint_position" or i == 1
            bits = _bits(role, i)
            if single_turn and cpr > 1 << bits:
                raise _wrong(spec, f"{cls}.encoders of node {n}: {cpr} counts per turn exceed the {bits}-bit {role}")
    peaks = getattr(plant, "peak_torque_nm", None)
    if not isinstance(peaks, tuple) or len(peaks) != len(nodes) or not all(p > 0 for p in peaks):
        raise _wrong(spec, f"{cls}.peak_torque_nm = {peaks!r}: must be a tuple of torques > 0 (Nm), one per node")
    x = plant.initial_state()
    try:
        dx = plant.derivatives(0.0, x, [0.0] * len(nodes))
        angles = plant.sensor_angles(x)
    except Exception as exc:  # a user's plant may raise anything: one line naming it
        raise _wrong(spec, f"{cls} at its initial state raised {type(exc).__name__}: {exc}") from exc
    if len(dx) != len(x) or not all(math.isfinite(v) for v in dx):
        raise _wrong(spec, f"{cls}.derivatives at the initial state: {list(dx)!r}, want {len(x)} finite numbers")
    if len(angles) != len(nodes) or any(len(a) != len(e) for a, e in zip(angles, encoders)):
        raise _wrong(spec, f"{cls}.sensor_angles must give, per node, one angle per encoder")
