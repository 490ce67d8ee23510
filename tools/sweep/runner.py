"""One run of a sweep: the drawn rig, each law, the numbers that go into ``runs.csv``.

A run is ``canrig run`` without the run folder, wired as ``canrig run`` wires a lockstep run
(:func:`canrig.tools.run.lockstep.lockstep`: the bring-up with ``[run] profile`` and
``[controller.drive]``, ``[run] faults``): the real firmware loop against the in-process rig over
canrig's ``direct`` bus, real frames through the real codec, the
samples kept in memory (a few thousand rows), no trace file. Every law of the sweep runs on the
same drawn plant (a paired comparison). Pure function of its arguments: any worker, same result.
"""

from __future__ import annotations

import copy
import math
from typing import Any

from canrig.tools.run.config import resolve_doc
from canrig.tools.run.lockstep import lockstep
from canrig.tools.run.metrics import joint_metrics
from canrig.tools.sweep.draw import DISTRIBUTIONS, draw, link_frequency_rad_s, run_seed

__all__ = ["COMPARE_FROM_S", "RESULT_KEYS", "run_index", "run_one"]

#: Residual vibration is the link's peak-to-peak from this time on, for every law alike (the end of
#: the FIR-DF planner's motion, where paper A compares the controllers; ``canrig report`` too).
COMPARE_FROM_S = 1.6

#: What a run reports, per law (``runs.csv`` columns after the drawn parameters).
RESULT_KEYS = (
    "completed",
    "fault",
    "residual_deg",
    "settling_time_s",
    "settled",
    "peak_torque_nm",
    "overshoot_deg",
    "final_error_deg",
)


def run_one(doc: dict[str, Any]) -> dict[str, Any]:
    """Run the complete configuration document *doc* (``canrig run``'s ``config.toml``) in
    lockstep; return :data:`RESULT_KEYS` for its one joint (the SEA link, or the arm's joint 1 and
    2 as ``..._1``/``..._2``).

    :raises canrig.runtime.configfile.ConfigError: *doc* is not a valid configuration.
    """
    resolved = resolve_doc(doc)
    with lockstep(resolved) as wired:  # bring-up settings and faults as canrig run has them
        app = wired.app
        res = wired.run()
    out: dict[str, Any] = {"completed": int(not res.faulted and not res.interrupted)}
    out["fault"] = res.faults[0].reason.value if res.faults else ("refused" if res.refused else "")
    cols = {c: i for i, c in enumerate(res.columns)}
    suffixes = [""] if len(app.joints) == 1 else [f"_{j + 1}" for j in range(len(app.joints))]
    for joint, sfx in zip(app.joints, suffixes):
        m = joint_metrics(res.columns, res.rows, joint) if res.rows and not res.faulted else {}
        pos, t = cols[joint.position_col], cols["t_s"]
        after = [row[pos] for row in res.rows if row[t] >= COMPARE_FROM_S] if m else []
        settle = m.get("settling_time_s")
        target = joint.target_rad
        final = m.get("final_position_rad")
        out.update(
            {
                f"residual_deg{sfx}": math.degrees(max(after) - min(after)) if after else None,
                f"settling_time_s{sfx}": settle,
                f"settled{sfx}": int(settle is not None) if m else None,
                f"peak_torque_nm{sfx}": m.get("peak_torque_nm"),
                f"overshoot_deg{sfx}": math.degrees(m["overshoot_rad"]) if m.get("overshoot_rad") is not None else None,
                f"final_error_deg{sfx}": math.degrees(target - final)
                if target is not None and final is not None
                else None,
            }
        )
    return out


def run_index(base: dict[str, Any], laws: tuple[str, ...], seed: int, index: int) -> list[dict[str, Any]]:
    """Run *index* of a sweep: draw the rig, run every law on it; one row per law.

    :param base: the resolved configuration document (nominal plant, the controller, duration).
    """
    plant = base["run"]["plant"]
    rig_tables = base.get("rig", {})
    nominal = {**{k: v for k, v in rig_tables.items() if not isinstance(v, dict)}, **rig_tables.get(plant, {})}
    drawn = draw(plant, nominal, seed, index)
    rseed = run_seed(seed, index)
    extra: dict[str, float] = {}
    if plant == "sea":  # paper A's SEA: the drawn plant's link frequency (draw.py: the papers' plants only)
        p = {**nominal, **drawn}
        extra["link_frequency_rad_s"] = link_frequency_rad_s(p, float(base["controller"]["sea"]["target_rad"]))
    rows = []
    for law in laws:
        doc = copy.deepcopy(base)
        doc["run"].update(law=law, seed=rseed)
        for d in DISTRIBUTIONS[plant]:
            table = doc["rig"] if d.table == "rig" else doc["rig"].setdefault(plant, {})
            table[d.key] = drawn[d.key]
        rows.append({"index": index, "law": law, "run_seed": rseed, **drawn, **extra, **run_one(doc)})
    return rows
