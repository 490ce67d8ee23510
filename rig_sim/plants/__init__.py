"""Plants the rig can simulate, by name."""

from __future__ import annotations

from typing import Any

from canrig.rig_sim.plants.arm2 import Arm2Params, Arm2Plant
from canrig.rig_sim.plants.sea import SeaParams, SeaPlant

__all__ = ["PLANTS", "default_substeps", "make_plant", "params_class"]

#: name -> (plant class, parameter dataclass)
PLANTS: dict[str, tuple[type[SeaPlant] | type[Arm2Plant], type[SeaParams] | type[Arm2Params]]] = {
    "sea": (SeaPlant, SeaParams),
    "arm2": (Arm2Plant, Arm2Params),
}


def params_class(name: str) -> type[SeaParams] | type[Arm2Params]:
    """Parameter dataclass of plant *name*.

    :raises ValueError: for an unknown plant (names the valid ones).
    """
    try:
        return PLANTS[name][1]
    except KeyError:
        raise ValueError(f"unknown plant {name!r} (valid: {', '.join(sorted(PLANTS))})") from None


def make_plant(name: str, params: Any = None) -> Any:
    """Instantiate plant *name* with *params* (default parameters if ``None``)."""
    if name not in PLANTS:
        params_class(name)  # raises with the valid names
    cls, pcls = PLANTS[name]
    return cls(params if params is not None else pcls())  # type: ignore[arg-type]  # PLANTS pairs them


def default_substeps(name: str, period_s: float) -> int:
    """RK4 sub-steps per SYNC period that keep plant *name*'s step at or below its ``max_step_s``."""
    import math

    max_step_s: float = PLANTS[name][0].max_step_s
    return max(1, math.ceil(period_s / max_step_s - 1e-9))
