"""``canrig bench``: measurements of the codec, the bus, the closed loop and the recorder.

Each section is a module with ``measure``, ``to_json`` and ``table``; :func:`run_bench` runs them
in order and merges their JSON: (d) :mod:`canrig.tools.bench.codec` (cantools against canrig's codec, per
message), (a)-(c) :mod:`canrig.tools.bench.closedloop` (raw bus, lockstep closed loop with its breakdown,
firmware step per law) and (e) :mod:`canrig.tools.bench.load` (worst-case bus load per plant).
"""

from __future__ import annotations

import platform
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import cantools

from canrig.tools.bench import ablation, closedloop, codec, load, sweepscale
from canrig.tools.bench import recorder as recorder_bench
from canrig.tools.bench.timing import FULL, QUICK

__all__ = ["BenchResult", "run_bench"]


@dataclass
class BenchResult:
    """What a bench run produced: the JSON document and the text tables."""

    data: dict[str, Any] = field(default_factory=dict)
    tables: list[str] = field(default_factory=list)

    def text(self) -> str:
        """All tables, blank-line separated."""
        return "\n\n".join(self.tables)


def run_bench(
    quick: bool = False,
    note: Callable[[str], None] | None = None,
    sweep: bool = False,
    recorder: bool = False,
    rounds: int | None = None,
) -> BenchResult:
    """Run every section (with *sweep*: the sweep's scaling only, :mod:`canrig.tools.bench.sweepscale`;
    with *recorder*: the trace recorder's paired cost only, :mod:`canrig.tools.bench.recorder`, in
    *rounds* rounds per plant).

    :param quick: fewer, shorter repeats (:data:`canrig.tools.bench.timing.QUICK`).
    :param note: called with a short label as each section starts (progress display).
    """
    plan = QUICK if quick else FULL
    t0 = time.perf_counter()
    result = BenchResult()
    result.data["bench"] = {
        "quick": quick,
        "repeat": plan.repeat,
        "repeat_target_ms": plan.target_ns / 1e6,
        "python": sys.version.split()[0],
        "cantools": cantools.__version__,
        "machine": f"{platform.machine()} {platform.system()} {platform.release()}",
    }
    sections: tuple[tuple[str, Any, Callable[[], Any]], ...] = (
        ("codec: cantools vs canrig, every message", codec, lambda: codec.measure(plan)),
        ("closed loop: raw bus, lockstep, firmware step per law", closedloop, lambda: closedloop.measure(quick)),
        ("what each optimisation buys", ablation, lambda: ablation.measure(quick)),
        ("bus load", load, load.measure),
    )
    if recorder:
        sections = (
            (
                "the trace recorder's cost, paired rounds",
                recorder_bench,
                lambda: recorder_bench.measure(quick, rounds),
            ),
        )
    elif sweep:
        sections = (
            (
                "sweep scaling: 1 and 2 local workers, 2-worker Dask LocalCluster",
                sweepscale,
                lambda: sweepscale.measure(quick),
            ),
        )
    for label, section, measure in sections:
        if note:
            note(label)
        measured = measure()
        result.data.update(section.to_json(measured))
        result.tables.append(section.table(measured))
    result.data["bench"]["digest_ok"] = all(v["ok"] for v in result.data.get("digest_check", {}).values()) and all(
        v.get("identical_rows", True) for v in result.data.get("sweep_scaling", {}).get("contenders", {}).values()
    )
    result.data["bench"]["elapsed_s"] = round(time.perf_counter() - t0, 2)
    return result
