"""``canrig report --sweep-runs N``: the Monte Carlo robustness section of the report.

Runs ``canrig sweep --plant sea --law rise-fir --law rise-zvdd --runs N`` into ``DIR/montecarlo/``
and returns the section appended to ``report.md``: the drawn distributions, the per-law table of
``sweep.json`` and the figure. The paper's robustness claim (FIR-DF tolerates a mistuned plant
better than a ZVDD tuned at one frequency) is answered with a distribution, not nine points.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from canrig.tools.sweep import run_sweep
from canrig.tools.sweep.report import markdown_table

__all__ = ["LAWS", "montecarlo_section"]

LAWS = ("rise-fir", "rise-zvdd")


def montecarlo_section(
    out_dir: Path, runs: int, *, seed: int = 0, workers: int = 2, progress: Callable[[str], None] | None = None
) -> str:
    """Run the sweep into ``out_dir/montecarlo`` and return the report's Markdown section."""
    folder = out_dir / "montecarlo"
    last = [0.0]

    def tick(done: int, total: int, elapsed: float) -> None:
        if progress is not None and (elapsed - last[0] >= 10.0 or done == total):
            last[0] = elapsed
            progress(f"canrig report: Monte Carlo {done}/{total} plants, {elapsed:.0f} s")

    outcome = run_sweep(folder, plant="sea", laws=LAWS, runs=runs, seed=seed, workers=workers, progress=tick)
    s = outcome.summary
    return _section(s, folder.name)


def _section(s: dict[str, Any], folder: str) -> str:
    dist = "\n".join(
        f"- `{s['distributions'][k]['table']}.{k}`: {v['draw']} (nominal {s['nominal'][k]!r})"
        for k, v in ((k, s["distributions"][k]) for k in s["distributions"])
    )
    fir, zv = s["per_law"].get("rise-fir", {}), s["per_law"].get("rise-zvdd", {})
    wins = ""
    if fir.get("residual_deg", {}).get("p50") is not None and zv.get("residual_deg", {}).get("p50") is not None:
        wins = (
            f"Median residual: `rise-fir` {fir['residual_deg']['p50']:.3f}° against `rise-zvdd` "
            f"{zv['residual_deg']['p50']:.3f}°; 95th percentile {fir['residual_deg']['p95']:.3f}° against "
            f"{zv['residual_deg']['p95']:.3f}°. `runs.csv` has, per drawn plant, both laws' numbers "
            "(the same plant for both), so the comparison is paired."
        )
    return "\n".join(
        [
            "",
            f"### Monte Carlo robustness: {s['runs_done']} drawn plants",
            "",
            f"`canrig sweep --plant sea --law rise-fir --law rise-zvdd --runs {s['runs']} --seed {s['seed']}` "
            f"({s['duration_s']:g} s per run, {s['executor']}, {s['elapsed_s']:.0f} s). Each run draws the rig from:",
            "",
            dist,
            "",
            "The controller, FIR-DF and the 11.5 rad/s ZVDD keep their nominal tuning. Residual = link "
            "peak-to-peak after 1.6 s; percentiles over the runs that completed (settling time: over those "
            "that settled).",
            "",
            markdown_table(s),
            "",
            wins,
            "",
            f"![Monte Carlo distributions]({folder}/sweep.png)",
            "",
            f"Files: `{folder}/runs.csv`, `{folder}/sweep.json`.",
            "",
        ]
    )
