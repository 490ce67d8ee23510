"""Bench (b'): what each optimisation of the closed loop buys, measured side by side.

The lockstep closed loop of (b) with every optimisation kept, then with one undone at a time and
with all undone: python-can's ``virtual`` bus instead of canrig's ``direct`` bus, the cantools codec
instead of the compiled one (:func:`canrig.dbc.codec.default_backend`), and the generic RK4 on
``plant.derivatives`` at 10 sub-steps instead of the plants' unrolled RK4 at their own maximum step.
Ticks per second (wall), best of a few repeats, all in this one run.
"""

from __future__ import annotations

from contextlib import nullcontext
from typing import Any

from canrig.dbc.codec import default_backend
from canrig.tools.bench.lockstep import PAIRS, _lockstep_tick_s
from canrig.tools.bench.report import grid

__all__ = ["VARIANTS", "measure", "table", "to_json"]

#: name -> (codec backend, generic physics, bus)
VARIANTS = {
    "all kept": (None, False, "direct"),
    "python-can virtual bus": (None, False, "virtual"),
    "cantools codec": ("cantools", False, "direct"),
    "generic RK4, 10 sub-steps": (None, True, "direct"),
    "none kept": ("cantools", True, "virtual"),
}


def measure(quick: bool = False) -> dict[str, dict[str, float]]:
    """Seconds per tick per variant and loop."""
    ticks, repeat = (1000, 1) if quick else (3000, 3)
    out: dict[str, dict[str, float]] = {}
    for name, (backend, generic, bus) in VARIANTS.items():
        out[name] = {}
        for key, (plant, law) in PAIRS.items():
            with default_backend(backend) if backend else nullcontext():
                out[name][key] = min(_lockstep_tick_s(plant, law, ticks, generic, bus=bus) for _ in range(repeat))
    return out


def to_json(m: dict[str, dict[str, float]]) -> dict[str, Any]:
    """``lockstep_ablation_ticks_per_s``: variant -> loop -> ticks/s."""
    return {"lockstep_ablation_ticks_per_s": {v: {k: round(1 / s) for k, s in row.items()} for v, row in m.items()}}


def table(m: dict[str, dict[str, float]]) -> str:
    return grid(
        "(b') lockstep ticks/s with each optimisation undone",
        ("variant", *PAIRS),
        [(v, *(f"{1 / row[k]:.0f}" for k in PAIRS)) for v, row in m.items()],
        left=1,
    )
