"""What ``canrig identify`` writes: ``identify.json``, ``identified.toml``, ``identify.png``."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from canrig.tools.identify.analyse import Identification
from canrig.tools.identify.fit import Estimate
from canrig.tools.identify.tuning import retuned_doc
from canrig.tools.run.config import write_config

__all__ = ["METHOD", "summary_lines", "to_json", "write_outputs"]

#: How the mode is estimated (``identify.json`` ``fit.method``).
METHOD = (
    "output-error fit of the linearised link equation q'' + 2 zeta omega q' + omega^2 q = omega^2 (g theta + c0), "
    "driven by the measured motor position (exact first-order-hold discretisation), by separable nonlinear least "
    "squares; 95 % intervals from the Jacobian with a Newey-West covariance"
)
CI_NOTE = (
    "95 % confidence intervals of the estimation noise (autocorrelated residuals accounted for); they do not "
    "include model error such as the linearisation about the operating point"
)


def _est(e: Estimate | None, digits: int = 6) -> dict[str, Any] | None:
    return None if e is None else e.to_json(digits)


def _r(x: float, digits: int = 6) -> float:
    return float(f"{x:.{digits}g}") if math.isfinite(x) else x


def to_json(ident: Identification) -> dict[str, Any]:
    """The ``identify.json`` document (keys: docs/identify.md)."""
    f, s, ph = ident.fit, ident.series, ident.physical
    lpr = ident.settings.link_counts_per_rev / (2.0 * math.pi)
    t0, t1 = f.window_s
    motor = ph.motor
    return {
        "link_frequency_rad_s": _est(f.omega_n),
        "damping_ratio": _est(f.zeta),
        "damped_frequency_rad_s": _est(f.omega_d),
        "decay_rate_per_s": _est(f.decay_rate),
        "static_gain": _est(f.gain),
        "stiffness_nm_per_rad": _est(ph.stiffness),
        "link_inertia_kg_m2": _est(ph.link_inertia),
        "ci_note": CI_NOTE,
        "physical": {
            "determined": ph.determined,
            "inertia_route": ph.inertia_route,
            "note": ph.note,
            "motor": None
            if motor is None
            else {
                "stiffness_nm_per_rad": _est(motor.stiffness_nm_per_rad),
                "motor_inertia_kg_m2": _est(motor.motor_inertia_kg_m2),
                "viscous_nm_s_per_rad": _est(motor.viscous_nm_s_per_rad),
                "coulomb_nm": _est(motor.coulomb_nm),
                "samples": motor.samples,
                "rms_residual_nm": _r(motor.rms_residual_nm, 4),
            },
        },
        "operating_point": {
            "link_rad": _r(f.operating_point_rad),
            "motor_rad": _r(float(f.theta_rad.mean())),
        },
        "window": {
            "start_s": _r(t0),
            "end_s": _r(t1),
            "how": ident.window.how,
            "samples": f.samples,
            "missing": f.missing,
            "cycles": _r(f.cycles, 4),
        },
        "fit": {
            "method": METHOD,
            "rms_residual_rad": _r(f.rms_residual_rad, 4),
            "rms_residual_counts": _r(f.rms_residual_rad * lpr, 4),
            "lag1_autocorrelation": _r(f.lag1_autocorrelation, 4),
            "hac_lags": f.hac_lags,
            "evaluations": f.evaluations,
        },
        "log_decrement": None
        if ident.logdec is None
        else {
            "peaks": ident.logdec.peaks,
            "damping_ratio": _r(ident.logdec.damping_ratio),
            "damped_frequency_rad_s": _r(ident.logdec.damped_frequency_rad_s),
        },
        "spectrum_peak_rad_s": _r(ident.spectrum_peak_rad_s, 5),
        "tuning": ident.tuning.to_json(),
        "source": {
            **ident.source,
            "node": s.node,
            "frames": s.frames,
            "syncs": s.syncs,
            "encoder_samples": int(s.tick.size),
            "rate_hz": _r(1.0 / ident.period_s, 8),
            "rate_source": ident.rate_source,
            "rejected": dict(sorted(s.rejected.items())),
            "emcy": [{"tick": tk, "code": f"0x{code:04X}"} for tk, code in s.emcy],
        },
        "warnings": list(ident.warnings),
    }


def write_outputs(ident: Identification, out_dir: Path, base_doc: dict[str, Any]) -> dict[str, Path]:
    """Write ``identify.json``, ``identified.toml`` (*base_doc* retuned) and ``identify.png``."""
    from canrig.tools.identify.plot import plot_identification  # matplotlib: late

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {
        "json": out_dir / "identify.json",
        "toml": out_dir / "identified.toml",
        "png": out_dir / "identify.png",
    }
    paths["json"].write_text(json.dumps(to_json(ident), indent=2) + "\n", encoding="utf-8")
    write_config(retuned_doc(base_doc, ident.tuning), paths["toml"])
    plot_identification(ident, paths["png"])
    return paths


def summary_lines(ident: Identification) -> list[str]:
    """A few lines for the terminal."""
    f, ph, tu = ident.fit, ident.physical, ident.tuning
    lo, hi = f.omega_n.ci95
    zlo, zhi = f.zeta.ci95
    t0, t1 = f.window_s
    out = [
        f"window {t0:.3f}-{t1:.3f} s ({f.samples} samples, {f.cycles:.1f} periods) at q = "
        f"{f.operating_point_rad:.4f} rad; rate {1.0 / ident.period_s:g} Hz ({ident.rate_source})",
        f"link frequency   {f.omega_n.value:.4f} rad/s   95 % CI [{lo:.4f}, {hi:.4f}]",
        f"damping ratio    {f.zeta.value:.5f}         95 % CI [{zlo:.5f}, {zhi:.5f}]",
        f"fit residual     {f.rms_residual_rad * ident.settings.link_counts_per_rev / (2 * math.pi):.2f} counts rms",
    ]
    if f.gain is not None:
        out.append(f"static gain      {f.gain.value:.4f} (theta -> q)")
    if ph.stiffness is not None:
        out.append(f"stiffness K      {ph.stiffness.value:.3f} Nm/rad ± {1.96 * ph.stiffness.std:.2g}")
    if ph.link_inertia is not None:
        out.append(f"link inertia M   {ph.link_inertia.value:.4f} kg m² ± {1.96 * ph.link_inertia.std:.2g}")
    out.append(f"({ph.note})")
    fir = (
        f"omega_c_rad_s = {tu.fir.omega_c_rad_s:g} kept (the mode is in its stop band)"
        if tu.fir_kept
        else f"omega_c_rad_s = {tu.fir.omega_c_rad_s:g}"
    )
    out.append(
        f"retuned: [controller.zvdd] omega_rad_s = {tu.zvdd.omega_rad_s:g}; [controller.fir] {fir} (worst |W| over "
        f"±{100 * tu.margin:.0f} %: FIR {tu.fir_worst_before:.4f} -> {tu.fir_worst_after:.4f}, ZVDD "
        f"{tu.zvdd_worst_before:.4f} -> {tu.zvdd_worst_after:.4f})"
    )
    out += [f"warning: {w}" for w in ident.warnings]
    return out
