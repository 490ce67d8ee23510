"""What ``canrig compare`` writes: ``compare.json``, ``compare.md`` (and, through
:mod:`canrig.tools.compare.plot`, ``compare.png``).

One :class:`LawRun` per law holds what its run folder's ``metrics.json`` says (keys:
:ref:`metrics-keys`) plus what the table needs from its samples: how many ticks the law's demand
was beyond the torque limit (the limiter clamped it), and the curves the plot overlays. The table
has one column per law and one row per metric (per joint for the arm).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["LawRun", "compare_doc", "markdown", "write_outputs"]

#: Samples kept per curve for the plot (a longer run is thinned by a stride).
PLOT_POINTS = 20_000


@dataclass
class LawRun:
    """One law's run in a comparison.

    :ivar curves: per joint name: ``t_s``, ``position_rad``, ``reference_rad``, ``error_rad``,
        ``torque_nm`` (commanded), numpy arrays (thinned to :data:`PLOT_POINTS`) for the plot.
    """

    law: str
    run_dir: Path
    exit_code: int
    metrics: dict[str, Any]
    limit_ticks: dict[str, int] = field(default_factory=dict)
    curves: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)

    @property
    def faulted(self) -> bool:
        return self.exit_code in (1, 2)

    @property
    def status(self) -> str:
        """``completed``, ``faulted: REASON at tick K``, ``refused: ...`` or ``interrupted``."""
        m = self.metrics
        if m.get("interrupted"):
            return f"interrupted after {m['ticks']} ticks"
        if m["faults"]:
            f = m["faults"][0]
            return (
                f"{'refused' if f['reason'] == 'refused' else 'faulted'}: {f['reason']} at tick {f.get('tick')}: "
                + (f.get("detail") or "")
            )
        return f"completed, {m['ticks']} ticks, digest {m['trace_digest'][:16]}"

    @classmethod
    def from_outcome(cls, law: str, outcome: Any, joints: Sequence[Any]) -> LawRun:
        """From a :class:`canrig.tools.run.session.RunOutcome` and the plant's joints."""
        result = outcome.result
        columns = list(result.columns)
        data = np.asarray(result.rows, dtype=float) if len(result.rows) else np.zeros((0, len(columns)))
        col = {c: i for i, c in enumerate(columns)}
        limit_ticks: dict[str, int] = {}
        curves: dict[str, dict[str, np.ndarray]] = {}
        stride = max(1, -(-len(data) // PLOT_POINTS))
        for j in joints:
            if not len(data) or j.position_col not in col:
                continue
            demand = data[:, col[j.demand_col]]
            limit_ticks[j.name] = int(np.count_nonzero(np.abs(demand) > j.torque_limit_nm))
            pos, ref = data[::stride, col[j.position_col]], data[::stride, col[j.reference_col]]
            curves[j.name] = {
                "t_s": data[::stride, col["t_s"]],
                "position_rad": pos,
                "reference_rad": ref,
                "error_rad": ref - pos,
                "torque_nm": data[::stride, col[j.command_col]],
            }
        return cls(law, outcome.out_dir, outcome.exit_code, outcome.metrics, limit_ticks, curves)

    def compute_us(self) -> dict[str, Any] | None:
        """The application's compute time per tick, the law included (``metrics.json``
        ``law_compute.compute_us``: p50, p99, max), ``None`` where the run does not report it."""
        block = self.metrics.get("law_compute")
        stats = block.get("compute_us") if isinstance(block, dict) else None
        return stats if isinstance(stats, dict) else None

    def to_json(self, base: Path | None = None) -> dict[str, Any]:
        """The law's entry of ``compare.json`` (its run folder relative to *base* if inside it)."""
        m = self.metrics
        return {
            "law": self.law,
            "run_folder": _relative(self.run_dir, base),
            "exit_code": self.exit_code,
            "status": self.status,
            "ticks": m["ticks"],
            "ticks_planned": m["ticks_planned"],
            "trace_digest": m["trace_digest"],
            "faults": m["faults"],
            "compute_us": self.compute_us(),
            "joints": [{**j, "limit_ticks": self.limit_ticks.get(j["name"])} for j in m["joints"]],
        }


def _relative(path: Path, base: Path | None) -> str:
    if base is not None:
        try:
            return path.resolve().relative_to(base.resolve()).as_posix()
        except ValueError:
            pass
    return str(path)


def compare_doc(
    runs: Sequence[LawRun],
    plant: str,
    resolved: Any,
    sweep: dict[str, Any] | None,
    *,
    interrupted: bool = False,
    base: Path | None = None,
) -> dict[str, Any]:
    """The ``compare.json`` document (run folders relative to *base*, the output folder)."""
    run = resolved.run
    doc: dict[str, Any] = {
        "plant": plant,
        "mode": run.mode,
        "duration_s": run.duration_s,
        "rate_hz": run.rate_hz,
        "seed": run.seed,
        "interrupted": interrupted,
        "laws": [r.to_json(base) for r in runs],
        "montecarlo": None,
    }
    if sweep is not None:
        doc["montecarlo"] = {
            "folder": "sweep",
            "runs": sweep["runs"],
            "runs_done": sweep["runs_done"],
            "seed": sweep["seed"],
            "interrupted": sweep["interrupted"],
            "per_law": sweep["per_law"],
        }
    return doc


def _deg(x: float | None) -> str:
    return "-" if x is None else f"{math.degrees(x):.3f}"


def _num(x: float | None, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


def _pcts(stats: dict[str, Any] | None, fmt: str) -> str:
    if not stats or stats.get("n", 0) == 0:
        return "-"
    return " / ".join(_num(stats.get(p), fmt) for p in ("p5", "p50", "p95"))


#: (label, metrics.json joint key, formatter): the per-joint rows of the table.
_JOINT_ROWS: tuple[tuple[str, str, Any], ...] = (
    ("settling time (s)", "settling_time_s", lambda v: _num(v, ".3f")),
    ("overshoot (deg)", "overshoot_rad", _deg),
    ("residual vibration, pp (deg)", "residual_pp_rad", _deg),
    ("steady-state error (deg)", "steady_state_error_rad", _deg),
    ("RMS error (deg)", "rms_error_rad", _deg),
    ("max error after 2 s (deg)", "max_error_after_2s_rad", _deg),
    ("peak demand (Nm)", "peak_demand_nm", lambda v: _num(v, ".2f")),
    ("peak torque (Nm)", "peak_torque_nm", lambda v: _num(v, ".2f")),
)


def table_rows(doc: dict[str, Any], code: str = "`") -> list[list[str]]:
    """The comparison as rows: a header (``metric``, one column per law), then one row per metric.

    :param code: what encloses law names and digests (Markdown's backtick; ``""`` for a terminal).
    """
    laws = doc["laws"]
    rows = [["metric", *(f"{code}{r['law']}{code}" for r in laws)]]
    rows.append(["run", *(("completed" if r["exit_code"] == 0 else r["status"].split(":")[0]) for r in laws)])
    names = [j["name"] for j in laws[0]["joints"]] if laws else []
    multi = len(names) > 1
    for n, name in enumerate(names):
        at = f", {name}" if multi else ""
        for label, key, fmt in _JOINT_ROWS:
            cells = [fmt(r["joints"][n].get(key)) for r in laws]
            if any(c != "-" for c in cells):  # a row no law has (the arm's residual) is left out
                rows.append([label + at, *cells])
        limit = laws[0]["joints"][n].get("torque_limit_nm")
        rows.append(
            [
                f"ticks beyond the {limit:g} Nm limit{at}",
                *(str(r["joints"][n].get("limit_ticks", "-")) for r in laws),
            ]
        )
    if any(r["compute_us"] for r in laws):
        rows.append(
            [
                "compute per tick, p50 / p99 / max (µs)",
                *(
                    " / ".join(_num((r["compute_us"] or {}).get(q), ".1f") for q in ("p50", "p99", "max"))
                    if r["compute_us"]
                    else "-"
                    for r in laws
                ),
            ]
        )
    rows.append(["ticks", *(f"{r['ticks']}/{r['ticks_planned']}" for r in laws)])
    rows.append(["trace digest", *(f"{code}{r['trace_digest'][:16]}{code}" for r in laws)])
    mc = doc.get("montecarlo")
    if mc:
        per = mc["per_law"]
        law_names = [r["law"] for r in laws]
        head = f"MC ({mc['runs_done']} plants)"
        rows.append(
            [
                f"{head}: completed / faulted",
                *(_mc(per, law, lambda e: f"{e['completed']} / {e['faulted']}") for law in law_names),
            ]
        )
        sfx = ["_1", "_2"] if multi else [""]
        for n, s in enumerate(sfx):
            at = f", {names[n]}" if multi else ""
            for label, key, fmt in (
                ("residual, deg pp, p5 / p50 / p95", "residual_deg", ".3f"),
                ("settling time s, p5 / p50 / p95", "settling_time_s", ".3f"),
                ("peak torque Nm, p5 / p50 / p95", "peak_torque_nm", ".2f"),
            ):
                if any(per.get(law, {}).get(key + s) for law in law_names):
                    rows.append(
                        [
                            f"{head}: {label}{at}",
                            *(_mc(per, law, lambda e, k=key + s, f=fmt: _pcts(e.get(k), f)) for law in law_names),
                        ]
                    )
    return rows


def _mc(per: dict[str, Any], law: str, cell: Any) -> str:
    entry = per.get(law)
    return "-" if entry is None else str(cell(entry))


def markdown(doc: dict[str, Any], plot: bool = True) -> str:
    """``compare.md``: what was compared, the table, the faults, where the run folders are (and,
    with *plot*, the overlay ``compare.png``)."""
    rows = table_rows(doc)
    lines = [
        f"# {doc['plant']}: {', '.join(r['law'] for r in doc['laws']) or '(no run finished)'}",
        "",
        f"Every law on the same rig: {doc['mode']}, {doc['duration_s']:g} s at {doc['rate_hz']:g} Hz, "
        f"seed {doc['seed']}. Angles in degrees; error = reference − position "
        "(definitions: docs/run-folder.md).",
        "",
    ]
    if doc.get("interrupted"):
        lines += ["**Interrupted**: the table holds the runs that finished.", ""]
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for n, r in enumerate(rows):
        lines.append("| " + " | ".join(c.ljust(w) for c, w in zip(r, widths)) + " |")
        if n == 0:
            lines.append(
                "|" + "|".join("-" * (w + 2) if i == 0 else "-" * (w + 1) + ":" for i, w in enumerate(widths)) + "|"
            )
    lines.append("")
    for r in doc["laws"]:
        for f in r["faults"]:
            lines.append(f"- `{r['law']}` {f['reason']} at tick {f.get('tick')}: {f.get('detail', '')}")
    mc = doc.get("montecarlo")
    if mc:
        for law, e in mc["per_law"].items():
            if e["faulted"]:
                lines.append(
                    f"- `{law}` faulted on {e['faulted']} of {e['runs']} drawn plants: "
                    + ", ".join(f"{k} {v}" for k, v in e["faults"].items())
                )
    if lines[-1] != "":
        lines.append("")
    lines.append("Run folders: " + ", ".join(f"`{r['run_folder']}`" for r in doc["laws"]) + ".")
    if mc:
        lines.append(
            f"Monte Carlo: `sweep/` ({mc['runs_done']} of {mc['runs']} drawn plants, seed {mc['seed']}; "
            "the distributions of `canrig sweep`, docs/sweep.md)."
        )
    lines.append("")
    if plot:
        lines += ["![positions, errors and torques of every law](compare.png)", ""]
    return "\n".join(lines)


def write_outputs(
    out_dir: Path, doc: dict[str, Any], joints: Sequence[Any] | None, runs: Sequence[LawRun] = ()
) -> None:
    """Write ``compare.json`` and ``compare.md``; with *joints* also ``compare.png`` from *runs*."""
    (out_dir / "compare.json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    drawn = bool(joints and runs and any(r.curves for r in runs))
    (out_dir / "compare.md").write_text(markdown(doc, plot=drawn), encoding="utf-8")
    if drawn and joints:
        from canrig.tools.compare.plot import plot_compare

        plot_compare(runs, joints, out_dir / "compare.png", f"{doc['plant']}: {len(runs)} laws on the same rig")
