"""``canrig sweep``: Monte Carlo robustness of control laws over the plant's uncertainty.

N runs; run ``i`` draws its rig from :data:`canrig.tools.sweep.draw.DISTRIBUTIONS` with a
generator seeded by (sweep seed, i) and runs every chosen law on it in lockstep
(:mod:`canrig.tools.sweep.runner`). Runs go to a local process pool or a Dask cluster
(:mod:`canrig.tools.sweep.execute`); whichever worker runs index i, its rows are the same, and
they are written in index order, so the same seed gives the same ``runs.csv``. Outputs:
:mod:`canrig.tools.sweep.output`. Ctrl-C stops the sweep and writes what finished.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from canrig.runtime.errors import CanrigError
from canrig.tools.run.config import resolve
from canrig.tools.sweep.draw import DISTRIBUTIONS
from canrig.tools.sweep.execute import ClusterError, results
from canrig.tools.sweep.output import summarise, write_csv, write_json, write_plot

__all__ = ["ClusterError", "SweepError", "SweepOutcome", "run_sweep"]


class SweepError(CanrigError):
    """Bad sweep arguments (a law of another plant, no runs)."""

    exit_code = 2


@dataclass
class SweepOutcome:
    """What a sweep produced."""

    out_dir: Path
    summary: dict[str, Any]
    rows: list[dict[str, Any]] = field(default_factory=list)
    interrupted: bool = False
    elapsed_s: float = 0.0

    @property
    def exit_code(self) -> int:
        return 130 if self.interrupted else 0


def run_sweep(
    out_dir: Path,
    *,
    plant: str,
    laws: tuple[str, ...],
    runs: int,
    seed: int,
    workers: int = 2,
    cluster: str | None = None,
    config: Path | None = None,
    duration_s: float | None = None,
    progress: Callable[[int, int, float], None] | None = None,
    note: Callable[[str], None] | None = None,
    plot: bool = True,
    cluster_timeout_s: float = 10.0,
) -> SweepOutcome:
    """Run the sweep and write ``runs.csv``, ``sweep.json`` and ``sweep.png`` into *out_dir*.

    :param progress: called as ``progress(done, runs, elapsed_s)`` after every finished index.
    :param cluster_timeout_s: how long to keep trying to reach a remote *cluster*'s scheduler (s).
    :raises SweepError: for no law, ``runs < 1``, or ``cluster_timeout_s <= 0``.
    :raises ClusterError: when the Dask cluster cannot be used.
    :raises ConfigError: for a bad *config*, or a law that cannot be loaded or is not for the plant.
    """
    if runs < 1:
        raise SweepError(f"--runs {runs}: must be >= 1")
    if not cluster_timeout_s > 0:
        raise SweepError(f"--cluster-timeout {cluster_timeout_s:g}: must be > 0 s")
    if not laws:
        raise SweepError("--law: give at least one law")
    if plant not in DISTRIBUTIONS:
        raise SweepError(
            f"--plant {plant}: canrig sweep draws the stated uncertainty of paper A's SEA (sea) and paper B's arm "
            f"(arm2) only; plant {plant} has no parameter distributions"
        )
    overrides: dict[str, Any] = {"plant": plant, "law": laws[0], "mode": "lockstep", "rig": "inproc", "bus": "direct"}
    if duration_s is not None:
        overrides["duration_s"] = duration_s
    for law in laws[1:]:  # every law through the one registry: a bad spec fails here, naming it
        resolve(config, {**overrides, "law": law})
    base = resolve(config, overrides).doc
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    by_index: dict[int, list[dict[str, Any]]] = {}
    interrupted = False
    executor = ""

    def started(what: str) -> None:
        nonlocal executor
        executor = what
        if note:
            note(what)

    gen = results(
        base,
        laws,
        seed,
        list(range(runs)),
        workers=workers,
        cluster=cluster,
        on_start=started,
        cluster_timeout_s=cluster_timeout_s,
    )
    try:
        for rows in gen:
            by_index[rows[0]["index"]] = rows
            if progress:
                progress(len(by_index), runs, time.monotonic() - t0)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        gen.close()
    elapsed = time.monotonic() - t0
    rows = [r for i in sorted(by_index) for r in by_index[i]]
    summary = {
        "plant": plant,
        "laws": list(laws),
        "runs": runs,
        "runs_done": len(by_index),
        "seed": seed,
        "duration_s": base["run"]["duration_s"],
        "rate_hz": base["run"]["rate_hz"],
        "interrupted": interrupted,
        "executor": executor,
        "workers": workers,
        "cluster": cluster,
        "elapsed_s": round(elapsed, 2),
        "runs_per_s": round(len(by_index) * len(laws) / elapsed, 3) if elapsed > 0 else None,
        "distributions": {
            d.key: {"table": f"rig.{plant}" if d.table == "plant" else "rig", "draw": d.describe()}
            for d in DISTRIBUTIONS[plant]
        },
        "nominal": {d.key: _nominal(base, plant, d.key, d.table) for d in DISTRIBUTIONS[plant]},
        "per_law": summarise(rows, laws),
    }
    write_csv(rows, out_dir / "runs.csv")
    write_json(summary, out_dir / "sweep.json")
    if plot and rows:
        write_plot(
            rows, laws, out_dir / "sweep.png", f"{plant}: {len(by_index)} drawn plants, seed {seed}, {', '.join(laws)}"
        )
    return SweepOutcome(out_dir=out_dir, summary=summary, rows=rows, interrupted=interrupted, elapsed_s=elapsed)


def _nominal(base: dict[str, Any], plant: str, key: str, table: str) -> Any:
    rig = base.get("rig", {})
    return rig.get(key) if table == "rig" else rig.get(plant, {}).get(key)
