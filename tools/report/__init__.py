"""``canrig report``: every law of both papers on its plant, the papers' figures, and what held.

:func:`build_report` runs the plan (:mod:`canrig.tools.report.plan`) in lockstep through
:func:`canrig.tools.run.session.run` (up to two worker processes), draws the figures
(:mod:`canrig.tools.report.figures_sea`, :mod:`canrig.tools.report.figures_arm`), computes the tables
(:mod:`canrig.tools.report.analysis`), checks the papers' claims (:mod:`canrig.tools.report.claims`) and writes
``report.md`` (:mod:`canrig.tools.report.markdown`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from pathlib import Path

from canrig.firmware_py.apps.arm2 import Arm2App
from canrig.firmware_py.plan.fir import fir_coefficients
from canrig.runtime.errors import CanrigError
from canrig.tools.report import figures_arm, figures_sea
from canrig.tools.report.analysis import arm_row, residual_after, sea_row
from canrig.tools.report.claims import arm_claims, sea_claims
from canrig.tools.report.execute import _say, execute, load_samples
from canrig.tools.report.identify_check import identify_specs
from canrig.tools.report.identify_stage import closed_loop_check
from canrig.tools.report.markdown import render
from canrig.tools.report.plan import (
    ARM_ORDER,
    SEA_ORDER,
    SWEEP_LAWS,
    SWEEP_SHIFTS,
    build_plan,
    inertia_for_shift,
    nominal_link_frequency,
    sweep_run_name,
)
from canrig.tools.report.power_section import power_row, power_section, power_specs
from canrig.tools.run.config import resolve

__all__ = ["ReportError", "build_report"]


class ReportError(CanrigError, RuntimeError):
    """A run of the report did not complete (the report would be misleading)."""


def _printed_bounds(law: str) -> list[float | None]:
    """Eq. 4 as printed, per joint, for the default configuration of *law*."""
    r = resolve(None, {"plant": "arm2", "law": law})
    task = dataclasses.replace(r.controller.task, torque_bound="printed")
    app = Arm2App(law, task, r.controller.tables, r.controller.period_s)
    return [b.total_nm for b in app.bounds]


def build_report(
    out_dir: Path,
    *,
    workers: int = 2,
    progress: Callable[[str], None] | None = _say,
    sweep: bool = True,
    sweep_runs: int = 0,
    sweep_seed: int = 0,
) -> Path:
    """Run everything and write ``out_dir/report.md`` with its figures; returns the report's path.

    :param sweep_runs: also run the Monte Carlo sweep of rise-fir against rise-zvdd on this many
        drawn plants and append its section (:mod:`canrig.tools.report.montecarlo`).

    :raises ReportError: if a run faulted or was refused.
    """
    t0 = time.monotonic()
    out_dir.mkdir(parents=True, exist_ok=True)
    specs = build_plan(sweep)
    # the closed-loop check of `canrig identify` rides with the sweep: its experiments run in this batch
    specs += identify_specs(SWEEP_SHIFTS) if sweep else []
    # paper B on a real power stage: the arm's laws once more on an undersized drive
    arm_specs = [s for s in specs if s.plant == "arm2"]
    specs += power_specs(arm_specs[0].duration_s) if arm_specs else []
    if progress is not None:
        progress(f"canrig report: {len(specs)} lockstep runs, {workers} at a time, into {out_dir / 'runs'}")
    records = execute(specs, out_dir / "runs", workers=workers, progress=progress)
    bad = [f"{name} (exit {rec.exit_code})" for name, rec in records.items() if rec.exit_code != 0]
    if bad:
        raise ReportError("runs did not complete: " + ", ".join(bad))
    samples = {name: load_samples(rec.out_dir) for name, rec in records.items()}

    sea = resolve(None, {"plant": "sea", "law": "rise-fir"})
    zv = resolve(None, {"plant": "sea", "law": "rise-zvdd"}).controller.tables["zvdd"]
    plant = sea.rig.plant_params
    w0 = nominal_link_frequency(plant, sea.controller.task.target_rad)
    sea_s = {law: samples[f"sea-{law}"] for law in SEA_ORDER}
    sea_rows = {law: sea_row(law, sea_s[law], records[f"sea-{law}"].metrics) for law in SEA_ORDER}

    shifts = SWEEP_SHIFTS if sweep else (0.0,)
    residual = {
        law: [math.degrees(residual_after(samples[sweep_run_name(law, s)])) for s in shifts] for law in SWEEP_LAWS
    }

    identify_lines: list[str] = []
    n_runs = len(specs)
    if sweep:
        nominal = {law: dict(zip(shifts, residual[law])) for law in SWEEP_LAWS}
        _rows, identify_lines, tuned = closed_loop_check(
            out_dir, records, shifts, nominal, specs[0].duration_s, workers=workers, progress=progress
        )
        n_runs += len(tuned)
        bad = [f"{name} (exit {rec.exit_code})" for name, rec in tuned.items() if rec.exit_code != 0]
        if bad:
            raise ReportError("runs did not complete: " + ", ".join(bad))

    arm_s = {law: samples[f"arm2-{law}"] for law in ARM_ORDER}
    arm_rows = {}
    for law in ARM_ORDER:
        printed = _printed_bounds(law)
        for j in (1, 2):
            arm_rows[(law, j)] = arm_row(law, j, arm_s[law], records[f"arm2-{law}"].metrics, printed[j - 1])
    arm_task = resolve(None, {"plant": "arm2"}).controller.task
    power_rows = [
        power_row(
            law,
            j,
            records[f"arm2-{law}"].metrics,
            records[f"power-arm2-{law}"].metrics,
            arm_s[law],
            arm_rows[(law, j)].start_demand_nm,
        )
        for law in ARM_ORDER
        for j in (1, 2)
    ]

    fig = {}
    c = sea.controller.tables
    fig["fig7"] = figures_sea.fig7(
        out_dir / "fig7_fir_response.png", c["fir"], zv, c["trajectory"], sea.controller.task.motor_target_rad, w0
    ).name
    fig["fig8"] = figures_sea.fig8(
        out_dir / "fig8_link_position.png", sea_s, SEA_ORDER, sea.controller.task.target_rad
    ).name
    fig["fig9"] = figures_sea.fig9(out_dir / "fig9_twist.png", sea_s, SEA_ORDER).name
    fig["fig11"] = figures_sea.fig11(out_dir / "fig11_motor_torque.png", sea_s, SEA_ORDER).name
    fig["sweep"] = figures_sea.sweep_figure(out_dir / "sweep_residual.png", shifts, residual, w0).name
    for j in (1, 2):
        fig[f"figB{j + 1}"] = figures_arm.tracking_figure(
            out_dir / f"figB{j + 1}_joint{j}_tracking.png", arm_s["atan"], j, j + 1
        ).name
        fig[f"figB{j + 3}"] = figures_arm.error_figure(
            out_dir / f"figB{j + 3}_joint{j}_error.png", arm_s, ARM_ORDER, j, j + 3
        ).name
        bounds = {law: arm_rows[(law, j)].bound_nm for law in ARM_ORDER}
        fig[f"figB{j + 5}"] = figures_arm.torque_figure(
            out_dir / f"figB{j + 5}_joint{j}_torque.png",
            arm_s,
            ARM_ORDER,
            j,
            j + 5,
            arm_task.torque_limit_nm[j - 1],
            bounds,
        ).name

    raw_sum = sum(fir_coefficients(c["fir"], normalise=False))
    q0_rad_s = nominal_link_frequency(plant, 0.0)
    ctx = {
        "elapsed_s": time.monotonic() - t0,
        "n_runs": n_runs,
        "rate_hz": sea.run.rate_hz,
        "seed": sea.run.seed,
        "figures": fig,
        "sea_duration_s": specs[0].duration_s,
        "arm_duration_s": records[f"arm2-{ARM_ORDER[0]}"].spec.duration_s,
        "friction": (
            f"viscous {plant.viscous_friction_nm_s_per_rad:g} Nm s/rad + Coulomb "
            f"{plant.coulomb_friction_nm:g} Nm (tanh-smoothed over {plant.coulomb_smoothing_rad_per_s:g} rad/s)"
        ),
        "setup_lines": [
            "- SEA rig (docs/design.md, 'The series elastic actuator'): "
            f"K = {plant.stiffness_nm_per_rad:g} Nm/rad, G = {plant.gravity_nm:g} Nm, "
            f"M = {plant.link_inertia_kg_m2:g} kg m², C = {plant.link_damping_nm_s_per_rad:g} Nm s/rad, "
            f"J = {plant.motor_inertia_kg_m2:g} kg m², gear friction {plant.viscous_friction_nm_s_per_rad:g} θ' + "
            f"{plant.coulomb_friction_nm:g} tanh(θ'/{plant.coulomb_smoothing_rad_per_s:g}) Nm, drive peak "
            f"{plant.peak_torque_nm:g} Nm. M, C, J and the friction are ours (the paper does not publish them).",
            f"- Link frequency with the motor held: {w0:.2f} rad/s at q_d = 0.6 rad, {q0_rad_s:.2f} rad/s at q = 0: "
            f'gravity moves it by only {100 * (q0_rad_s / w0 - 1):.1f} %, so the paper\'s "10-13 rad/s" reads as '
            "model uncertainty, which the sweep below covers.",
            "- Two-link arm (docs/design.md, 'The two-link arm'): the paper's M, C, G, Fv; drives clamp at "
            "120 / 20 Nm. The controller carries its own copy of the model (`[controller.arm2]`), "
            "equal to the rig's here.",
            "- Controller: the firmware of `canrig run`, unchanged; every figure is drawn from the runs' "
            "`samples.csv`.",
        ],
        "sea_rows": [sea_rows[law] for law in SEA_ORDER],
        "sweep_intro": (
            f"The rig's link inertia is scaled (M / (1 + shift)²) so that the link frequency moves from -30 % to "
            f"+50 % of its nominal {w0:.2f} rad/s; the controller is not told (its model, FIR-DF and the ZVDD "
            f"tuned at {zv.omega_rad_s:g} rad/s stay as they are). Residual = q peak-to-peak after 1.6 s."
        ),
        "sweep_shifts": shifts,
        "sweep_omegas": [w0 * (1 + s) for s in shifts],
        "sweep_inertias": [inertia_for_shift(s, plant) for s in shifts],
        "sweep_residual_deg": residual,
        "sea_claims": sea_claims(sea_rows, shifts, residual),
        "identify_section": identify_lines,
        "arm_rows": [arm_rows[(law, j)] for law in ARM_ORDER for j in (1, 2)],
        "arm_claims": arm_claims(arm_rows),
        "power_section": power_section(power_rows, records[f"power-arm2-{ARM_ORDER[0]}"].spec.duration_s),
        "misprints": [
            f"- Paper A, eq. 18: the FIR coefficients as printed sum to {raw_sum:.4f}, not 1 (eq. 9); unnormalised, "
            "the link would land 6 % off target. We normalise them (`[controller.fir] normalise = true`); Fig. 7 "
            "shows both responses.",
            "- Paper A, Table 1: the ZVDD amplitudes are printed as 0, 0.3125, 0.5, 0.1875. That train cancels "
            "11.5 rad/s only to first order and starts with an empty impulse; we use the textbook undamped ZVDD "
            "1/8, 3/8, 3/8, 1/8 at 0, T/2, T, 3T/2 (the printed times).",
            '- Paper B writes "tan" in eq. 20 and Fig. 1; it means arctan (p = π/2).',
            "- Paper B, eq. 4: as printed, with every factor at its own maximum, it refuses the paper's own gains "
            "(joint 1); the firmware checks the pointwise reading by default and reports both.",
            "- Paper B, eq. 2 at 1 kHz: discretised exactly, the sampled pseudo-velocity reads 1.27 × the error "
            "velocity of a ramp (μT / (1 − e^(−μT)) with μT = 0.5), so the sampled laws' derivative action is "
            "about 27 % stronger than the continuous one.",
        ],
    }
    text = render(ctx=ctx)
    if sweep_runs:
        from canrig.tools.report.montecarlo import montecarlo_section

        text += montecarlo_section(out_dir, sweep_runs, seed=sweep_seed, workers=workers, progress=progress)
    path = out_dir / "report.md"
    path.write_text(text, encoding="utf-8")
    if progress is not None:
        progress(f"canrig report: wrote {path} in {time.monotonic() - t0:.0f} s")
    return path
