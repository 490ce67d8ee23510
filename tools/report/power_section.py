"""Paper B's claim on a real power stage: the arm's three laws against an undersized drive.

Paper B argues that a law whose torque is bounded by construction suits actuators with bounded
inputs. A real amplifier bounds more than the peak: its I²t protection folds the current back to
the continuous limit once the demand has stayed above it for long enough (docs/drive.md, "The
power stage"). This section runs each law once more on the same arm, with joint 1's drive set to a
continuous limit below the linear law's start demand (:data:`UNDERSIZED`, ``[rig.power]``), and
reports, per law and joint, how long the drive spent in I²t foldback, how much of the I²t limit
the stock drive of the main runs used, and what the foldback did to tracking.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from canrig.rig_sim.power import STOCK
from canrig.tools.report.plan import ARM_ORDER, RunSpec

__all__ = ["UNDERSIZED", "PowerRow", "power_row", "power_section", "power_specs"]

#: ``[rig.power]`` of the undersized drive: joint 1 on 12 A peak (96 Nm at 8 Nm/A, above every law's
#: peak demand, so the peak limit never acts) but 5 A continuous (40 Nm, below the linear law's start
#: demand of about 66 Nm and below the load's RMS) for 0.5 s at peak; joint 2 stock.
UNDERSIZED: dict[str, list[float]] = {
    "peak_current_a": [12.0, 12.0],
    "continuous_current_a": [5.0, 5.0],
    "peak_time_s": [0.5, 1.0],
}


def power_specs(duration_s: float) -> list[RunSpec]:
    """The runs of this section: every arm law on the undersized drive."""
    return [
        RunSpec(f"power-arm2-{law}", "arm2", law, duration_s, power={k: list(v) for k, v in UNDERSIZED.items()})
        for law in ARM_ORDER
    ]


@dataclass(frozen=True)
class PowerRow:
    """One law, one joint: the stock drive's run against the undersized drive's."""

    law: str
    joint: int
    continuous_nm: float
    start_demand_nm: float
    rms_demand_nm: float
    stock_i2t_peak: float
    foldback_s: float
    i2t_peak: float
    stock_rms_error_deg: float | None
    rms_error_deg: float | None
    stock_max_error_deg: float | None
    max_error_deg: float | None


def _deg(x: float | None) -> float | None:
    return None if x is None else math.degrees(x)


def power_row(
    law: str,
    joint: int,
    stock: Mapping[str, Any],
    undersized: Mapping[str, Any],
    stock_samples: Mapping[str, np.ndarray],
    start_demand_nm: float,
) -> PowerRow:
    """Numbers of *joint* from the metrics of the stock run and the undersized-drive run; the RMS of
    the torque the controller sent in the stock run (its samples)."""
    node = str(joint)
    rate = float(undersized["rate_hz"])
    j_stock, j_small = stock["joints"][joint - 1], undersized["joints"][joint - 1]
    kt = STOCK["arm2"][joint - 1][0]  # the arm's stock torque constants (Nm/A)
    return PowerRow(
        law=law,
        joint=joint,
        continuous_nm=UNDERSIZED["continuous_current_a"][joint - 1] * kt,
        start_demand_nm=start_demand_nm,
        rms_demand_nm=float(np.sqrt(np.mean(np.square(stock_samples[f"tau{joint}_cmd_nm"])))),
        stock_i2t_peak=float(stock["rig"]["i2t_peak"][node]),
        foldback_s=int(undersized["rig"]["foldback_syncs"][node]) / rate,
        i2t_peak=float(undersized["rig"]["i2t_peak"][node]),
        stock_rms_error_deg=_deg(j_stock["rms_error_after_2s_rad"]),
        rms_error_deg=_deg(j_small["rms_error_after_2s_rad"]),
        stock_max_error_deg=_deg(j_stock["max_error_after_2s_rad"]),
        max_error_deg=_deg(j_small["max_error_after_2s_rad"]),
    )


def _stage(position: int) -> str:
    """``12 A peak (96 Nm), 5 A continuous (40 Nm), 0.5 s at peak`` of the undersized drive."""
    kt = STOCK["arm2"][position][0]
    peak, cont = UNDERSIZED["peak_current_a"][position], UNDERSIZED["continuous_current_a"][position]
    return (
        f"{peak:g} A peak ({peak * kt:g} Nm), {cont:g} A continuous ({cont * kt:g} Nm), "
        f"{UNDERSIZED['peak_time_s'][position]:g} s at peak"
    )


def _f(x: float | None, fmt: str = ".3f") -> str:
    return "-" if x is None else format(x, fmt)


def power_section(rows: Sequence[PowerRow], duration_s: float) -> list[str]:
    """The section's Markdown lines."""
    from canrig.tools.report.markdown import table

    header = [
        "law",
        "joint",
        "start demand (Nm)",
        "RMS command, stock (Nm)",
        "continuous limit (Nm)",
        "stock drive: I²t used (%)",
        "foldback (s)",
        "rms error >2 s, stock → undersized (°)",
        "max error >2 s, stock → undersized (°)",
    ]
    body = [
        [
            f"`{r.law}`",
            str(r.joint),
            _f(r.start_demand_nm, ".1f"),
            _f(r.rms_demand_nm, ".1f"),
            _f(r.continuous_nm, ".0f"),
            _f(100 * r.stock_i2t_peak, ".0f"),
            _f(r.foldback_s, ".2f"),
            f"{_f(r.stock_rms_error_deg)} → {_f(r.rms_error_deg)}",
            f"{_f(r.stock_max_error_deg)} → {_f(r.max_error_deg)}",
        ]
        for r in rows
    ]
    first = [r for r in rows if r.joint == 1]
    folded = ", ".join(f"`{r.law}` {r.foldback_s:.2f} s" for r in first)
    if not any(r.foldback_s for r in first):
        reading = "No law folds joint 1's drive back: the undersized drive's I²t budget covers every law's demand."
    elif all(r.foldback_s > 0 and r.rms_demand_nm > r.continuous_nm for r in first):
        reading = (
            f"Every law folds joint 1's drive back ({folded}): each law's RMS command (the stock runs) is "
            "above the continuous limit, whatever its peak. A law bounded by construction bounds the peak "
            "current; the I²t protection limits the RMS current, which the reference's load decides, and "
            "none of the three laws escapes it."
        )
    else:
        reading = f"Time in foldback on joint 1: {folded}."
    worst = max(first, key=lambda r: r.rms_error_deg or 0.0)
    reading += (
        f" Tracking suffers most for `{worst.law}`: rms error after 2 s "
        f"{_f(worst.stock_rms_error_deg)}° on the stock drive, {_f(worst.rms_error_deg)}° on this one."
    )
    return [
        "### Paper B on a real power stage (I²t foldback)",
        "",
        f"{duration_s:g} s per run. The same three laws, once more, with joint 1's drive undersized "
        f"(`[rig.power]`): {_stage(0)}, the continuous limit below the linear law's start demand; joint 2: "
        f"{_stage(1)}. Above the continuous "
        "limit the drive integrates (i² − Ic²) dt and, once that reaches (Ip² − Ic²) tp, folds the current "
        'back to the continuous limit (Copley\'s I²t, docs/drive.md). "Stock drive: I²t used" is the '
        "most of that limit the main runs' drives used: below 100 % they never folded back.",
        "",
        table(header, body),
        "",
        reading,
        "",
    ]
