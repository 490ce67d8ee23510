"""Running the closed-loop check inside ``canrig report`` (after the first batch of runs).

The identification experiments run with the report's other runs (:func:`identify_specs`); this
stage identifies each one, runs the retuned ``rise-zvdd`` / ``rise-fir`` on the same rigs as a
second batch, and returns the section of ``report.md``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from canrig.tools.report.analysis import residual_after
from canrig.tools.report.execute import RunRecord, execute, load_samples
from canrig.tools.report.figures_identify import identify_figure
from canrig.tools.report.identify_check import (
    IDENTIFY_LAWS,
    CheckRow,
    check_rows,
    identify_run_name,
    identify_runs,
    tuned_run_name,
    tuned_specs,
)
from canrig.tools.report.identify_section import identify_section

__all__ = ["closed_loop_check"]

FIGURE = "identify_closed_loop.png"


def closed_loop_check(
    out_dir: Path,
    records: Mapping[str, RunRecord],
    shifts: Sequence[float],
    nominal_deg: Mapping[str, Mapping[float, float]],
    duration_s: float,
    *,
    workers: int,
    progress: Callable[[str], None] | None,
) -> tuple[list[CheckRow], list[str], dict[str, RunRecord]]:
    """Identify every shifted rig, rerun the planners retuned, and build the section.

    :param records: the first batch, holding the identification runs.
    :param nominal_deg: law -> shift -> residual after 1.6 s with the nominal tuning (deg).
    :returns: the rows, the markdown lines and the second batch's records.
    """
    identified = identify_runs({s: records[identify_run_name(s)].out_dir for s in shifts})
    if progress is not None:
        progress(
            "canrig report: identified "
            + ", ".join(f"{100 * s:+.0f} %: {identified[s].omega.value:.3f} rad/s" for s in shifts)
        )
    specs = tuned_specs(identified, duration_s)
    tuned = execute(specs, out_dir / "runs", workers=workers, progress=progress)
    retuned_deg = {
        law: {s: math.degrees(residual_after(load_samples(tuned[tuned_run_name(law, s)].out_dir))) for s in shifts}
        for law in IDENTIFY_LAWS
    }
    metrics = {law: {s: tuned[tuned_run_name(law, s)].metrics for s in shifts} for law in IDENTIFY_LAWS}
    rows = check_rows(identified, nominal_deg, retuned_deg, metrics)
    identify_figure(out_dir / FIGURE, rows)
    intro = [
        "For each rig of the sweep, `canrig identify` runs its experiment (law `identify`: a 2 s move to the "
        "operating point, then two 0.02 rad motor steps, each held 3 s while the link rings; same limiter, "
        "supervisor and watchdogs as every run), identifies the mode from the run's trace, and writes "
        "`identified.toml`; then `rise-zvdd` and `rise-fir` run again on the same rig with it (commands: "
        "`canrig identify --config RIG.toml --out DIR`, `canrig run --config DIR/identified.toml --law LAW`). "
        "The rig's true frequency is the motor-held natural frequency sqrt((K + G cos q0)/M) at the window's "
        "operating point q0, its true damping ratio C/(2 M ω). The ZVDD is retuned to the identified ω; the "
        "FIR-DF keeps N = 8, Tp = 1 s and ω_B = 2 rad/s (the motion still ends at 1.6 s); it is kept as "
        "configured when its worst residual ratio over ±10 % of the identified ω is within its 5 % stop band, "
        "otherwise ω_C moves to where that worst ratio is smallest. The retuned ZVDD's motion lasts "
        "0.6 s + 3π/ω, longer than 1.6 s below 9.4 rad/s, so its residual after its own motion end is given too.",
    ]
    return rows, identify_section(rows, FIGURE, intro), tuned
