"""A sweep's outputs: ``runs.csv``, ``sweep.json`` and ``sweep.png``.

``runs.csv``: one row per run (index, law), in index then law order, with the drawn parameters
and the results; numbers are written with ``repr`` (the shortest text that reads back to the same
float), so a sweep repeated with the same seed gives the same file byte for byte. ``sweep.json``:
per law the p5/p50/p95 of the residual vibration, the settling time and the peak torque over the
runs that completed (the settling time over those that settled), and how many faulted or never
settled.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["METRICS", "summarise", "write_csv", "write_json", "write_plot"]

#: (runs.csv column, sweep.json key, label): the distributions summarised per law.
METRICS = (
    ("residual_deg", "residual_deg", "residual vibration after 1.6 s (deg pp)"),
    ("settling_time_s", "settling_time_s", "settling time, +-0.5 deg (s)"),
    ("peak_torque_nm", "peak_torque_nm", "peak torque (Nm)"),
)


def _text(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def columns(rows: Sequence[dict[str, Any]]) -> list[str]:
    """The CSV header: the first row's keys in order, then any others (arm joints) in order seen."""
    out: list[str] = []
    for r in rows:
        for k in r:
            if k not in out:
                out.append(k)
    return out


def write_csv(rows: Sequence[dict[str, Any]], path: str | Path) -> None:
    cols = columns(rows)
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(cols)
        for r in rows:
            w.writerow([_text(r.get(c)) for c in cols])


def _pct(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"p5": None, "p50": None, "p95": None, "mean": None, "n": 0}
    a = np.asarray(values, dtype=float)
    p5, p50, p95 = (float(x) for x in np.percentile(a, [5, 50, 95]))
    return {"p5": p5, "p50": p50, "p95": p95, "mean": float(a.mean()), "n": int(a.size)}


def summarise(rows: Sequence[dict[str, Any]], laws: Sequence[str]) -> dict[str, Any]:
    """Per law: ``runs``, ``completed``, ``faulted``, ``never_settled``, ``faults`` (by reason) and
    the percentiles of :data:`METRICS` (arm: per joint, keys suffixed ``_1``/``_2``)."""
    out: dict[str, Any] = {}
    keys = [c for c in columns(rows) if any(c == m or c.startswith(m + "_") for m, _k, _l in METRICS)]
    settled_keys = [c for c in columns(rows) if c == "settled" or c.startswith("settled_")]
    for law in laws:
        mine = [r for r in rows if r["law"] == law]
        ok = [r for r in mine if r.get("completed")]
        faults: dict[str, int] = {}
        for r in mine:
            if not r.get("completed"):
                faults[r.get("fault") or "unknown"] = faults.get(r.get("fault") or "unknown", 0) + 1
        entry: dict[str, Any] = {
            "runs": len(mine),
            "completed": len(ok),
            "faulted": len(mine) - len(ok),
            "faults": dict(sorted(faults.items())),
            "never_settled": {k: sum(1 for r in ok if r.get(k) == 0) for k in settled_keys}
            if len(settled_keys) > 1
            else sum(1 for r in ok if r.get("settled") == 0),
        }
        for k in keys:
            entry[k] = _pct([float(r[k]) for r in ok if r.get(k) is not None and not math.isnan(float(r[k]))])
        out[law] = entry
    return out


def write_json(doc: dict[str, Any], path: str | Path) -> None:
    Path(path).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")


def write_plot(rows: Sequence[dict[str, Any]], laws: Sequence[str], path: str | Path, title: str) -> None:
    """``sweep.png``: the distribution of each metric per law (empirical CDFs), and for the SEA the
    residual against the drawn link frequency (where each shaper wins)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = []
    for col in columns(rows):
        for base, key, label in METRICS:
            if (col == base or col.startswith(base + "_")) and any(r.get(col) is not None for r in rows):
                keys.append((col, key, label if col == base else f"{label}, joint {col.rsplit('_', 1)[1]}"))
    sea = any("link_frequency_rad_s" in r for r in rows)
    n = len(keys) + (1 if sea else 0)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.6), squeeze=False)
    axes = axes[0]
    for ax, (col, _k, label) in zip(axes, keys):
        for law in laws:
            v = np.sort(
                [float(r[col]) for r in rows if r["law"] == law and r.get("completed") and r.get(col) is not None]
            )
            if v.size:
                ax.step(v, np.arange(1, v.size + 1) / v.size, where="post", label=f"{law} (n={v.size})")
        ax.set_xlabel(label)
        ax.set_ylabel("fraction of runs")
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8, loc="lower right")
    if sea:
        ax = axes[-1]
        for law in laws:
            pts = [
                (r["link_frequency_rad_s"], r["residual_deg"]) for r in rows if r["law"] == law and r.get("completed")
            ]
            if pts:
                x, y = zip(*pts)
                ax.scatter(x, y, s=6, alpha=0.5, label=law)
        ax.set_xlabel("drawn link frequency (rad/s)")
        ax.set_ylabel("residual (deg pp)")
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
