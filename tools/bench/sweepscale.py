"""``canrig bench --sweep``: sweep throughput with 1 and 2 local workers and a 2-worker Dask
``LocalCluster``, side by side in one run.

Each contender runs the same drawn plants (the same indices of one sweep seed, ``sea`` with
``rise-fir`` and ``rise-zvdd``, 2 s each) through :func:`canrig.tools.sweep.execute.results`;
runs per second = (plants x laws) / wall time from the first task submitted to the last result,
with the pool or cluster already up (its start-up is reported apart). The contenders' rows must
be identical (the same seed gives the same runs on any worker): the bench says so.
"""

from __future__ import annotations

import time
from typing import Any

from canrig.tools.bench.report import grid
from canrig.tools.run.config import resolve
from canrig.tools.sweep.execute import results

__all__ = ["CONTENDERS", "measure", "table", "to_json"]

#: name -> (workers, cluster)
CONTENDERS = {"local, 1 worker": (1, None), "local, 2 workers": (2, None), "dask LocalCluster, 2 workers": (2, "local")}
LAWS = ("rise-fir", "rise-zvdd")


def _one(base: dict[str, Any], plants: int, workers: int, cluster: str | None) -> dict[str, Any]:
    t_start = time.perf_counter()
    first: list[float] = []
    rows: dict[int, list[dict[str, Any]]] = {}

    def started(_what: str) -> None:
        first.append(time.perf_counter())

    for r in results(base, LAWS, 7, list(range(plants)), workers=workers, cluster=cluster, on_start=started):
        rows[r[0]["index"]] = r
    t_end = time.perf_counter()
    t0 = first[0] if first else t_start
    return {
        "runs": plants * len(LAWS),
        "wall_s": t_end - t0,
        "startup_s": t0 - t_start,
        "runs_per_s": plants * len(LAWS) / (t_end - t0),
        "rows": [x for i in sorted(rows) for x in rows[i]],
    }


def measure(quick: bool = False) -> dict[str, Any]:
    """Runs per second per contender, and whether they agree row for row."""
    plants = 6 if quick else 16
    base = resolve(None, {"plant": "sea", "law": LAWS[0], "duration_s": 2.0, "bus": "direct"}).doc
    out: dict[str, Any] = {"plants": plants, "laws": list(LAWS), "duration_s": 2.0, "contenders": {}}
    reference = None
    for name, (workers, cluster) in CONTENDERS.items():
        try:
            r = _one(base, plants, workers, cluster)
        except Exception as exc:  # noqa: BLE001 - e.g. Dask not installed: say so in the table
            out["contenders"][name] = {"error": f"{type(exc).__name__}: {exc}"}
            continue
        rows = r.pop("rows")
        if reference is None:
            reference = rows
        r["identical_rows"] = rows == reference
        out["contenders"][name] = r
    return out


def to_json(m: dict[str, Any]) -> dict[str, Any]:
    """``sweep_runs_per_s`` per contender, and the details under ``sweep_scaling``."""
    return {
        "sweep_runs_per_s": {k: round(v["runs_per_s"], 3) for k, v in m["contenders"].items() if "runs_per_s" in v},
        "sweep_scaling": m,
    }


def table(m: dict[str, Any]) -> str:
    one = m["contenders"].get("local, 1 worker", {}).get("runs_per_s")
    body = []
    for name, v in m["contenders"].items():
        if "error" in v:
            body.append((name, "-", "-", "-", "-", v["error"]))
            continue
        body.append(
            (
                name,
                str(v["runs"]),
                f"{v['runs_per_s']:.2f}",
                f"{v['runs_per_s'] / one:.2f}" if one else "-",
                f"{v['startup_s']:.1f}",
                "identical" if v["identical_rows"] else "DIFFERENT",
            )
        )
    return grid(
        f"sweep scaling: {m['plants']} drawn SEA plants x {', '.join(m['laws'])}, {m['duration_s']:g} s each",
        ("workers", "runs", "runs/s", "x 1 worker", "start-up s", "rows vs 1 worker"),
        body,
        foot="runs/s from the first task submitted to the last result; start-up (pool or cluster) apart",
        left=1,
    )
