"""``report.md``: the tables, the figures, and what held of each paper's claims in our model."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from canrig.tools.report.analysis import ArmRow, SeaRow
from canrig.tools.report.figures_arm import LABELS as ARM_LABELS
from canrig.tools.report.figures_sea import LABELS as SEA_LABELS

__all__ = ["Claim", "render", "table"]


@dataclass(frozen=True)
class Claim:
    """A paper's claim, what our rig shows, and the verdict (``held``, ``partly``, ``did not hold``)."""

    paper: str
    verdict: str
    ours: str


def _f(x: float | None, fmt: str = ".3f") -> str:
    return "-" if x is None else format(x, fmt)


def table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def sea_table(rows: Sequence[SeaRow]) -> str:
    return table(
        [
            "controller",
            "rise 90 % (s)",
            "settling ±0.5° (s)",
            "overshoot (°)",
            "motion end (s)",
            "residual after motion end (° pp)",
            "residual after 1.6 s (° pp)",
            "final twist θ−q (°)",
            "ss error (°)",
            "peak torque (Nm)",
        ],
        [
            [
                SEA_LABELS.get(r.law, r.law) + f" `{r.law}`",
                _f(r.rise_time_s),
                _f(r.settling_time_s),
                _f(r.overshoot_deg),
                _f(r.motion_end_s, ".3f"),
                _f(r.residual_own_deg),
                _f(r.residual_1p6_deg),
                _f(r.final_twist_deg),
                _f(r.steady_state_error_deg),
                _f(r.peak_torque_nm, ".2f") + (" (limit hit)" if r.limit_hit else ""),
            ]
            for r in rows
        ],
    )


def arm_table(rows: Sequence[ArmRow]) -> str:
    return table(
        [
            "law",
            "joint",
            "settling ±0.5° (s)",
            "overshoot (°)",
            "RMS error after 2 s (°)",
            "max error after 2 s (°)",
            "max demand in 0.1 s (Nm)",
            "peak demand (Nm)",
            "peak command (Nm)",
            "limit (Nm)",
            "limit hit",
        ],
        [
            [
                ARM_LABELS.get(r.law, r.law) + f" `{r.law}`",
                str(r.joint),
                _f(r.settling_time_s),
                _f(r.overshoot_deg),
                _f(r.rms_error_after_2s_deg, ".4f"),
                _f(r.max_error_after_2s_deg, ".4f"),
                _f(r.start_demand_nm, ".2f"),
                _f(r.peak_demand_nm, ".2f"),
                _f(r.peak_torque_nm, ".2f"),
                _f(r.limit_nm, "g"),
                "yes" if r.limit_hit else "no",
            ]
            for r in rows
        ],
    )


def bound_table(rows: Sequence[ArmRow]) -> str:
    return (
        table(
            [
                "law",
                "joint",
                "eq. 4 pointwise (Nm)",
                "eq. 4 as printed (Nm)",
                "limit (Nm)",
                "peak demand (Nm)",
                "start allowed (pointwise / printed)",
            ],
            [
                [
                    f"`{r.law}`",
                    str(r.joint),
                    _f(r.bound_nm, ".2f"),
                    _f(r.printed_bound_nm, ".2f"),
                    _f(r.limit_nm, "g"),
                    _f(r.peak_demand_nm, ".2f"),
                    f"{'yes' if r.bound_nm <= r.limit_nm else 'refused'} / "
                    f"{'yes' if (r.printed_bound_nm or 0) <= r.limit_nm else 'refused'}",
                ]
                for r in rows
                if r.bound_nm is not None
            ],
        )
        + "\n\nThe linear law has no bound (its feedback is not saturated)."
    )


def sweep_table(
    shifts: Sequence[float],
    omegas: Sequence[float],
    inertias: Sequence[float],
    residual_deg: Mapping[str, Sequence[float]],
) -> str:
    laws = list(residual_deg)
    rows = []
    for i, s in enumerate(shifts):
        vals = {law: residual_deg[law][i] for law in laws}
        best = min(vals, key=lambda law: vals[law])
        rows.append(
            [f"{100 * s:+.0f} %", f"{omegas[i]:.2f}", f"{inertias[i]:.4f}"]
            + [f"{vals[law]:.3f}" for law in laws]
            + [f"`{best}`"]
        )
    return table(["shift", "link ω (rad/s)", "M (kg m²)"] + [f"`{law}` (° pp)" for law in laws] + ["least"], rows)


def _claims(claims: Sequence[Claim]) -> str:
    out = []
    for c in claims:
        out.append(f"- **{c.verdict}.** Paper: {c.paper}  \n  Our rig: {c.ours}")
    return "\n".join(out)


def render(*, ctx: Mapping[str, Any]) -> str:
    """The whole report; *ctx* carries every number and file name (see :mod:`canrig.tools.report`)."""
    f = ctx["figures"]

    def img(key: str, alt: str) -> str:
        return f"![{alt}]({f[key]})"

    parts = [
        "# canrig report: both papers' comparisons on our rig",
        "",
        f"Generated by `canrig report` in {ctx['elapsed_s']:.0f} s: {ctx['n_runs']} lockstep runs at "
        f"{ctx['rate_hz']:g} Hz over python-can's virtual bus (real CAN frames between controller and rig, "
        f"seed {ctx['seed']}), run folders under `runs/`. **Our model is the authority for our numbers, the "
        "paper for its own**; where they differ it is said below.",
        "",
        "## Setup",
        "",
        *ctx["setup_lines"],
        "",
        "## Paper A (Yin et al. 2018): SEA, FIR-DF planner + RISE against PD-type regulators and ZVDD",
        "",
        f"{ctx['sea_duration_s']:g} s per run. Residuals are peak-to-peak of the link position q; "
        '"after 1.6 s" uses the same window for every controller (1.6 s = end of the FIR-DF motion; the '
        "set-point regulators plan no motion, so their motion end is taken as 1.6 s too). "
        f"Gear friction in every SEA run (it decides how long the PD-type regulators ring): {ctx['friction']}.",
        "",
        sea_table(ctx["sea_rows"]),
        "",
        img("fig7", "Fig. 7"),
        "",
        img("fig8", "Fig. 8"),
        "",
        img("fig9", "Fig. 9"),
        "",
        img("fig11", "Fig. 11"),
        "",
        "### Robustness sweep (the paper only claims it)",
        "",
        ctx["sweep_intro"],
        "",
        sweep_table(ctx["sweep_shifts"], ctx["sweep_omegas"], ctx["sweep_inertias"], ctx["sweep_residual_deg"]),
        "",
        img("sweep", "Robustness sweep"),
        "",
        *ctx.get("identify_section", []),
        "### Paper A's claims against our rig",
        "",
        _claims(ctx["sea_claims"]),
        "",
        "## Paper B (Liu et al. 2009): bounded-torque tracking on the two-link arm",
        "",
        f"{ctx['arm_duration_s']:g} s per run, positions only (17-bit joint encoders), pseudo-velocity filter "
        "mu = 500 discretised exactly (zero-order hold on e), r(0) = 0; the arm starts at rest at q = 0, so the "
        "initial errors are 5° and 10°. **Every arm number and figure includes the one-period (1 ms) command "
        "delay of the sampled loop** (docs/timing.md, 'One tick': a command acts from the next SYNC). "
        "Tracking joints have no set "
        "point: settling time is the last entry of the tracking error into ±0.5°, overshoot the largest error "
        "of the opposite sign to the initial one.",
        "",
        arm_table(ctx["arm_rows"]),
        "",
        "The a-priori bound of eq. 4, computed by the firmware before the drives are enabled "
        "(`[controller.arm2] torque_bound`: `pointwise` is the default the pre-flight check uses):",
        "",
        bound_table(ctx["arm_rows"]),
        "",
        *[img(k, k) + "\n" for k in ("figB2", "figB3", "figB4", "figB5", "figB6", "figB7")],
        "### Paper B's claims against our rig",
        "",
        _claims(ctx["arm_claims"]),
        "",
        *ctx.get("power_section", []),
        "## Misprints and readings",
        "",
        *ctx["misprints"],
        "",
    ]
    return "\n".join(parts)
