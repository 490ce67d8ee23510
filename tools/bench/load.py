"""Bench (e): worst-case bus load of each plant's frame schedule (computed, not timed).

From the DBC and its schedule (:mod:`canrig.dbc.busload`): the mean load over the hyperperiod, the
busiest tick, and -- because a status also goes out whenever the statusword changes -- the load
if it changed on every tick (e.g. the internal-limit bit chattering while the torque saturates).
"""

from __future__ import annotations

from typing import Any

from canrig.dbc.busload import BusLoad, bus_load
from canrig.dbc.schedule import cyclic_schedule
from canrig.tools.bench.report import grid

__all__ = ["PLANTS", "TARGET_PCT", "LoadRow", "measure", "table", "to_json"]

#: The plants the bench budgets, and their targets (% at 1 kHz on 1 Mbit/s, issue 7): specific to
#: the papers' two plants, whose frame schedules the DBC defines (a plug-in plant reuses one of them).
PLANTS = ("sea", "arm2")
TARGET_PCT = {"sea": 35.0, "arm2": 50.0}

LoadRow = tuple[BusLoad, BusLoad]  # (the schedule, the same with every status on every tick)


def measure(rate_hz: float = 1000.0, bitrate: int = 1_000_000) -> dict[str, LoadRow]:
    """Per plant: its cyclic schedule's load, and the load with statuses on every tick."""
    out = {}
    for plant in PLANTS:
        chatter = {m.name: 1 for m in cyclic_schedule(plant) if m.name.startswith("STATUS_")}
        out[plant] = (bus_load(plant, rate_hz, bitrate), bus_load(plant, rate_hz, bitrate, chatter))
    return out


def to_json(rows: dict[str, LoadRow]) -> dict[str, Any]:
    """``bus_load_pct`` (keys ``sea``, ``arm2``), ``bus_peak_tick_pct`` and the details."""
    return {
        "bus_load_pct": {p: round(r[0].load_pct, 3) for p, r in rows.items()},
        "bus_peak_tick_pct": {p: round(r[0].peak_tick_pct, 3) for p, r in rows.items()},
        "bus_load": {
            p: {**r[0].as_dict(), "status_every_tick_load_pct": round(r[1].load_pct, 3)} for p, r in rows.items()
        },
    }


def table(rows: dict[str, LoadRow]) -> str:
    """Bus load per plant as a text table, with each plant's frames below it."""
    head = ("plant", "bits/tick", "load %", "target %", "peak tick %", "status every tick %")
    body = [
        (
            plant,
            f"{load.bits_per_tick:.2f}",
            f"{load.load_pct:.2f}",
            f"{TARGET_PCT.get(plant, float('nan')):.0f}",
            f"{load.peak_tick_pct:.1f}",
            f"{chatter.load_pct:.2f}",
        )
        for plant, (load, chatter) in rows.items()
    ]
    any_load = next(iter(rows.values()))[0]
    title = f"bus load: worst case (bit stuffing), {any_load.rate_hz:g} Hz on {any_load.bitrate / 1e6:g} Mbit/s"
    foot = [
        f"  {plant}: " + ", ".join(f"{n} {b}" + (f"/{e}" if e > 1 else "") for n, e, b in load.frames)
        for plant, (load, _) in rows.items()
    ]
    foot.append("  (message bits[/N: every N-th SYNC]; peak tick: tick 0, every cyclic frame due at once)")
    return grid(title, head, body, "\n".join(foot), left=1)
