"""The hop table of a real-time run: where a tick's round trip goes, process by process.

Joins the marks of the controller, the bus hub and the rig (:mod:`canrig.runtime.hops`, files
``hops-*.bin`` of the run folder) by tick, and summarises each hop -- the time between two
consecutive marks of a tick -- as p50/p99/p99.9/max over the ticks that have both marks. All marks
are on one clock (``CLOCK_MONOTONIC``), so hops between processes are wall time from one process's
mark to the next's: the socket, the kernel waking the reader, and its read.
"""

from __future__ import annotations

import json
import math
from array import array
from pathlib import Path
from typing import Any

from canrig.firmware_py.stats import percentile
from canrig.runtime.hops import read_hops

__all__ = ["HOPS", "hop_table", "load_marks", "summarise"]

#: (label, (process, mark) from, (process, mark) to). Hops whose marks are missing (no hub file
#: with python-can-remote's server) are merged: see :func:`summarise`.
HOPS: tuple[tuple[str, tuple[str, str], tuple[str, str]], ...] = (
    ("controller: woken -> SYNC sent", ("controller", "wake"), ("controller", "sync_sent")),
    ("SYNC: controller -> hub", ("controller", "sync_sent"), ("hub", "sync_in")),
    ("SYNC: hub relays", ("hub", "sync_in"), ("hub", "sync_out")),
    ("SYNC: hub -> rig", ("hub", "sync_out"), ("rig", "sync_in")),
    ("rig: decode + physics", ("rig", "sync_in"), ("rig", "physics_done")),
    ("rig: sample encoders, build frames", ("rig", "physics_done"), ("rig", "frames_built")),
    ("rig: send frames", ("rig", "frames_built"), ("rig", "fb_sent")),
    ("feedback: rig -> hub", ("rig", "fb_sent"), ("hub", "fb_in")),
    ("feedback: hub relays", ("hub", "fb_in"), ("hub", "fb_out")),
    ("feedback: hub -> controller, decoded", ("hub", "fb_out"), ("controller", "fb_decoded")),
)
#: Summary rows: (label, from, to).
TOTALS = (
    ("round trip: SYNC sent -> feedback decoded", ("controller", "sync_sent"), ("controller", "fb_decoded")),
    ("controller: feedback decoded -> command sent", ("controller", "fb_decoded"), ("controller", "cmd_sent")),
    ("tick: woken -> command sent", ("controller", "wake"), ("controller", "cmd_sent")),
)


def load_marks(run_dir: str | Path, files: dict[str, str]) -> dict[str, dict[str, array[float]]]:
    """``{process: {mark: per-tick times}}`` from the hop files present in *run_dir*."""
    out: dict[str, dict[str, array[float]]] = {}
    for process, name in files.items():
        path = Path(run_dir) / name
        if path.exists():
            out[process] = read_hops(path)[1]
    return out


def _deltas(marks: dict[str, dict[str, array[float]]], a: tuple[str, str], b: tuple[str, str]) -> list[float]:
    xa = marks.get(a[0], {}).get(a[1])
    xb = marks.get(b[0], {}).get(b[1])
    if xa is None or xb is None:
        return []
    return [tb - ta for ta, tb in zip(xa, xb) if not (math.isnan(ta) or math.isnan(tb))]


def _stats(d: list[float]) -> dict[str, float | int | None]:
    if not d:
        return {"n": 0, "p50": None, "p99": None, "p999": None, "max": None}
    v = sorted(d)
    return {
        "n": len(v),
        "p50": percentile(v, 0.5) * 1e6,
        "p99": percentile(v, 0.99) * 1e6,
        "p999": percentile(v, 0.999) * 1e6,
        "max": v[-1] * 1e6,
    }


def summarise(marks: dict[str, dict[str, array[float]]]) -> dict[str, Any]:
    """Per hop and per total: ``n``, ``p50``, ``p99``, ``p999``, ``max`` (us). Without the hub's
    marks, its three hops on each way are one: ``controller -> server -> rig`` and back."""
    rows: list[dict[str, Any]] = []
    hops = list(HOPS)
    if "hub" not in marks:
        hops = [h for h in hops if "hub" not in (h[1][0], h[2][0])]
        hops.insert(1, ("SYNC: controller -> server -> rig", ("controller", "sync_sent"), ("rig", "sync_in")))
        hops.append(
            ("feedback: rig -> server -> controller, decoded", ("rig", "fb_sent"), ("controller", "fb_decoded"))
        )
    for label, a, b in hops:
        rows.append({"hop": label, "from": "/".join(a), "to": "/".join(b), **_stats(_deltas(marks, a, b))})
    totals = [
        {"hop": label, "from": "/".join(a), "to": "/".join(b), **_stats(_deltas(marks, a, b))} for label, a, b in TOTALS
    ]
    return {"hops": rows, "totals": totals, "processes": sorted(marks)}


def _fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:.1f}"


def hop_table(summary: dict[str, Any]) -> str:
    """The table ``canrig hops`` prints."""
    head = ("hop", "n", "p50 us", "p99 us", "p99.9 us", "max us")
    body = [
        (r["hop"], str(r["n"]), _fmt(r["p50"]), _fmt(r["p99"]), _fmt(r["p999"]), _fmt(r["max"]))
        for r in summary["hops"]
    ]
    body.append(("", "", "", "", "", ""))
    body += [
        (r["hop"], str(r["n"]), _fmt(r["p50"]), _fmt(r["p99"]), _fmt(r["p999"]), _fmt(r["max"]))
        for r in summary["totals"]
    ]
    widths = [max(len(row[i]) for row in [head, *body]) for i in range(len(head))]
    lines = [
        "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(row, widths))).rstrip()
        for row in [head, *body]
    ]
    return "\n".join(lines)


def write_json(summary: dict[str, Any], path: str | Path) -> None:
    Path(path).write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
