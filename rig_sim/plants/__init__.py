"""Plants the rig can simulate, by name."""

from __future__ import annotations

from typing import Any

from rig_sim.plants.arm2 import Arm2Params, Arm2Plant
from rig_sim.plants.sea import SeaParams, SeaPlant

__all__ = ["PLANTS", "make_plant", "params_class", "default_substeps"]

#: name -> (plant class, parameter dataclass)
PLANTS: dict[str, tuple[type, type]] = {
    "sea": (SeaPlant, SeaParams),
    "arm2": (Arm2Plant, Arm2Params),
}


def params_class(name: str) -> type:
    """Parameter dataclass of plant *name*.

    :raises ValueError: for an unknown plant (names the valid ones).
    """
    try:
        return PLANTS[name][1]
    except KeyError:
        raise ValueError(f"unknown plant {name!r} (valid: {', '.join(sorted(PLANTS))})") from None


def make_plant(name: str, params: Any = None) -> Any:
    """Instantiate plant *name* with *params* (default parameters if ``None``)."""
    cls, pcls = PLANTS[name] if name in PLANTS else (None, None)
    if cls is None:
        params_class(name)  # raises with the valid names
    return cls(params if params is not None else pcls())


def default_substeps(name: str, period_s: float) -> int:
    """RK4 sub-steps per SYNC period that keep plant *name*'s step at or below its ``max_step_s``."""
    import math

    return max(1, math.ceil(period_s / PLANTS[name][0].max_step_s - 1e-9))
