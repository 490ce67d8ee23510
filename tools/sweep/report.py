"""The sweep's summary as text (``canrig sweep``) and Markdown (``canrig report --sweep-runs``)."""

from __future__ import annotations

from typing import Any

__all__ = ["markdown_table", "summary_table"]


def _f(x: float | None, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


def _rows(summary: dict[str, Any]) -> list[tuple[str, ...]]:
    out = []
    for law, e in summary["per_law"].items():
        ns = e["never_settled"]
        ns_txt = str(ns) if isinstance(ns, int) else "/".join(str(v) for v in ns.values())
        cells = [law, f"{e['completed']}/{e['runs']}", str(e["faulted"]), ns_txt]
        for key, fmt in (("residual_deg", ".3f"), ("settling_time_s", ".3f"), ("peak_torque_nm", ".2f")):
            stats = e.get(key) or e.get(key + "_1") or {}
            cells.append(" / ".join(_f(stats.get(p), fmt) for p in ("p5", "p50", "p95")))
        out.append(tuple(cells))
    return out


HEAD = (
    "law",
    "completed",
    "faulted",
    "never settled",
    "residual after 1.6 s, deg pp (p5 / p50 / p95)",
    "settling time s (p5 / p50 / p95)",
    "peak torque Nm (p5 / p50 / p95)",
)


def summary_table(summary: dict[str, Any]) -> str:
    """A plain-text table, one line per law."""
    rows = [HEAD, *_rows(summary)]
    widths = [max(len(r[i]) for r in rows) for i in range(len(HEAD))]
    lines = [
        f"{summary['plant']}: {summary['runs_done']} drawn plants (seed {summary['seed']}, {summary['duration_s']:g} s "
        f"each), {summary['elapsed_s']:.0f} s on {summary['executor']}"
    ]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    return "\n".join(lines)


def markdown_table(summary: dict[str, Any]) -> str:
    """The same as a Markdown table."""
    lines = ["| " + " | ".join(HEAD) + " |", "|" + "---|" * len(HEAD)]
    lines += ["| " + " | ".join(r) + " |" for r in _rows(summary)]
    return "\n".join(lines)
