"""``canrig bench --recorder``: what the trace recorder costs a lockstep tick, paired.

A host whose speed drifts (this project's 2-core machine: by up to 2x within minutes) makes the
least traced tick minus the least untraced one a difference of two moments. Here every round
runs the three contenders one right after the other — no trace, the recorder in-process, the
recorder with its writer process — in an order that rotates from round to round, so that each
round's differences are taken at one moment; the figures are the medians over the rounds, with
their quartiles. Per plant (``sea``/``rise-fir``, ``arm2``/``atan``), on thread CPU per tick:

- ``writer_vs_in_process``: the writer's tick over the in-process one (median, quartiles) and in
  how many rounds the writer's was the cheaper;
- ``share``: 1 - untraced tick / traced tick, per recorder (the recorder's whole cost: its own code,
  the caches it leaves cold, what the writer's work on another core takes from this one);
- ``own_code``: the recorder's own batches on the loop's thread, timed inside the run;
- ``writer_cpu_us_per_tick``: the writer process's CPU for the frames, on the other core.

Every traced run of a plant must give one ``trace_digest`` (the digest check).
"""

from __future__ import annotations

import itertools
import statistics
from typing import Any

from canrig.tools.bench.lockstep import PAIRS, _lockstep_run
from canrig.tools.bench.report import grid

__all__ = ["CONTENDERS", "TRACED", "measure", "table", "to_json"]

#: The lockstep rows of the closed-loop section with a trace on the direct bus: ``direct`` (a
#: writer process where there is a spare CPU) and the recorder writing the file itself (what a
#: run does by default).
TRACED = ("direct", "direct, trace in-process")

#: name -> _lockstep_run keywords
CONTENDERS: dict[str, dict[str, Any]] = {
    "no trace": {"trace": False},
    "in-process": {"trace": True, "process": False},
    "writer process": {"trace": True, "process": True},
}


def _quartiles(xs: list[float]) -> tuple[float, float, float]:
    if len(xs) < 2:
        return xs[0], xs[0], xs[0]
    q = statistics.quantiles(xs, n=4, method="inclusive")
    return q[0], statistics.median(xs), q[2]


def measure(quick: bool = False, rounds: int | None = None) -> dict[str, Any]:
    """Paired rounds per plant; returns the per-round figures and the digests.

    :param rounds: rounds per plant (default 12; 4 with *quick*).
    """
    n = rounds if rounds is not None else (4 if quick else 12)
    ticks = 2000 if quick else 10000
    orders = list(itertools.permutations(CONTENDERS))
    out: dict[str, Any] = {"rounds": n, "ticks": ticks, "plants": {}}
    for key, (plant, law) in PAIRS.items():
        _lockstep_run(plant, law, 300)  # warm-up
        runs: list[dict[str, dict[str, float]]] = []
        digests: set[str] = set()
        for i in range(n):
            got: dict[str, dict[str, float]] = {}
            for name in orders[i % len(orders)]:
                got[name], digest = _lockstep_run(plant, law, ticks, **CONTENDERS[name])
                if digest is not None:
                    digests.add(digest)
            runs.append(got)
        out["plants"][key] = {"runs": runs, "digests": sorted(digests)}
    return out


def _summary(runs: list[dict[str, dict[str, float]]]) -> dict[str, Any]:
    ratio = [r["writer process"]["cpu"] / r["in-process"]["cpu"] for r in runs]
    traced = ("in-process", "writer process")
    share = {t: [1.0 - r["no trace"]["cpu"] / r[t]["cpu"] for r in runs] for t in traced}
    own = {t: [r[t]["recorder_cpu"] / r[t]["cpu"] for r in runs] for t in traced}
    writer = [r["writer process"]["writer_cpu"] for r in runs if "writer_cpu" in r["writer process"]]
    return {
        "writer_vs_in_process": {
            "quartiles": [round(x, 3) for x in _quartiles(ratio)],
            "writer_cheaper_rounds": sum(x < 1.0 for x in ratio),
        },
        "share_pct": {t: [round(x * 100, 1) for x in _quartiles(v)] for t, v in share.items()},
        "own_code_pct": {t: round(statistics.median(v) * 100, 1) for t, v in own.items()},
        "writer_cpu_us_per_tick": round(statistics.median(writer) * 1e6, 2) if writer else None,
    }


def to_json(m: dict[str, Any]) -> dict[str, Any]:
    """``recorder_paired`` (per plant: ``writer_vs_in_process`` quartiles and the rounds the
    writer won, ``share_pct`` and ``own_code_pct`` per recorder, ``writer_cpu_us_per_tick``;
    ``rounds``, ``ticks``) and ``digest_check``."""
    return {
        "recorder_paired": {
            "rounds": m["rounds"],
            "ticks": m["ticks"],
            **{key: _summary(p["runs"]) for key, p in m["plants"].items()},
        },
        "digest_check": {key: {"ok": len(p["digests"]) == 1, "traced": p["digests"]} for key, p in m["plants"].items()},
    }


def table(m: dict[str, Any]) -> str:
    """The paired figures per plant."""
    body = []
    for key, p in m["plants"].items():
        s = _summary(p["runs"])
        q = s["writer_vs_in_process"]["quartiles"]
        for t in ("in-process", "writer process"):
            lo, med, hi = s["share_pct"][t]
            body.append(
                (
                    key,
                    t,
                    f"{med:.1f}",
                    f"{lo:.1f}..{hi:.1f}",
                    f"{s['own_code_pct'][t]:.1f}",
                    f"{q[1]:.3f} ({q[0]:.3f}..{q[2]:.3f}), cheaper in "
                    f"{s['writer_vs_in_process']['writer_cheaper_rounds']}/{m['rounds']}"
                    if t == "writer process"
                    else "",
                    f"{s['writer_cpu_us_per_tick']:.1f}"
                    if t == "writer process" and s["writer_cpu_us_per_tick"]
                    else "",
                    "identical" if len(p["digests"]) == 1 else "DIFFERENT",
                )
            )
    return grid(
        f"the trace recorder's cost, paired: {m['rounds']} rounds of {m['ticks']} lockstep ticks per plant, "
        "the contenders one after the other in a rotating order (thread CPU of the loop; target < 10 %)",
        ("loop", "recorder", "share %", "quartiles", "own code %", "tick vs in-process", "writer us", "digest"),
        body,
        foot="share: 1 - untraced tick / traced tick, the median over the rounds; own code: the recorder's "
        "batches timed inside the run; writer us: the writer process's CPU per tick, on another core",
        left=2,
    )


# -- the closed-loop section's recorder lines (canrig bench without --recorder) --------------


def _paired_recorder(rounds: list[dict[str, dict[str, float]]]) -> dict[str, dict[str, float]]:
    """The recorder's cost with minus without it, paired: per round (the runs of one round follow
    each other, so they share the machine's moment), the traced run's thread CPU per tick minus
    the untraced one's; the median over the rounds, in s per tick and as a share of the traced tick.

    The least of each across rounds, subtracted, would pair two different moments: on a host whose
    speed drifts, that difference is mostly noise."""
    out: dict[str, dict[str, float]] = {}
    for name in TRACED:
        cost = [r[name]["cpu"] - r["direct, no trace"]["cpu"] for r in rounds]
        share = [1.0 - r["direct, no trace"]["cpu"] / r[name]["cpu"] for r in rounds]
        out[name] = {"s_per_tick": statistics.median(cost), "share": statistics.median(share)}
    return out


def _recorder(m: dict[str, Any], key: str, name: str = "direct") -> tuple[float, float]:
    """The recorder's cost per tick (s) and its share of the tick: with minus without it, the
    median of the rounds' paired differences (thread CPU)."""
    r = m["recorder"][key][name]
    return r["s_per_tick"], r["share"]


def _recorder_inside(m: dict[str, Any], key: str, name: str) -> tuple[float, float]:
    """The recorder's batches on the loop's thread, timed inside the run: s per tick and share of
    the tick (thread CPU)."""
    lk = m["lockstep"][key][name]
    return lk["recorder_cpu"], lk["recorder_cpu"] / lk["cpu"]


def _recorder_line(m: dict[str, Any], name: str) -> str:
    how = "writer process" if name == "direct" else "in-process"
    parts = []
    for key in PAIRS:
        us, pct = _recorder_inside(m, key, name)
        d_us, d_pct = _recorder(m, key, name)
        parts.append(
            f"{key} {d_us * 1e6:.1f} us = {d_pct * 100:.1f} % of a tick ({name} minus no trace, "
            f"median of the rounds), of which {us * 1e6:.1f} us = {pct * 100:.1f} % in its own code"
        )
    return f"recorder, {how} (thread CPU of the loop; target < 10 %): " + "; ".join(parts)
