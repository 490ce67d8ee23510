"""``identify.png``: the fit over the window, its residual, the spectrum, and the planners'
residual ratio before and after retuning."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from canrig.firmware_py.plan.fir import fir_impulses
from canrig.firmware_py.plan.shaper import residual_ratio
from canrig.firmware_py.plan.zvdd import zvdd_impulses
from canrig.tools.identify.analyse import Identification

__all__ = ["plot_identification"]


def plot_identification(ident: Identification, path: Path) -> Path:
    """Draw the four panels into *path* (PNG)."""
    f = ident.fit
    counts = ident.settings.link_counts_per_rev / (2.0 * math.pi)
    fig, axes = plt.subplots(4, 1, figsize=(9, 12))
    ax = axes[0]
    ax.plot(f.t_s, np.degrees(f.q_rad), ".", ms=1.5, color="tab:blue", label="q measured (ENCODERS load_position)")
    ax.plot(f.t_s, np.degrees(f.model_rad), "-", lw=0.9, color="tab:red", label="fit")
    ax2 = ax.twinx()
    ax2.plot(f.t_s, np.degrees(f.theta_rad), "-", lw=0.7, color="tab:gray", alpha=0.6)
    ax2.set_ylabel("motor theta (deg, grey)")
    lo, hi = f.omega_n.ci95
    ax.set_title(
        f"link mode: omega = {f.omega_n.value:.4f} rad/s [{lo:.4f}, {hi:.4f}], zeta = {f.zeta.value:.4f} "
        f"[{f.zeta.ci95[0]:.4f}, {f.zeta.ci95[1]:.4f}] (95 %)",
        fontsize=9,
    )
    ax.set_ylabel("link q (deg)")
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(True, alpha=0.3)
    ax = axes[1]
    ax.plot(f.t_s, f.residual_rad * counts, lw=0.6)
    ax.set_ylabel("residual (link counts)")
    ax.set_xlabel("time (s)")
    ax.set_title(f"residual: {f.rms_residual_rad * counts:.2f} counts rms", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax = axes[2]
    band = (ident.spectrum_rad_s > 0.3) & (ident.spectrum_rad_s < max(5.0 * f.omega_n.value, 10.0))
    ax.semilogy(ident.spectrum_rad_s[band], np.maximum(np.degrees(ident.spectrum_amp_rad[band]), 1e-9))
    ax.axvline(f.omega_n.value, color="tab:red", lw=0.8, label=f"identified {f.omega_n.value:.3f} rad/s")
    ax.axvline(ident.settings.zvdd.omega_rad_s, color="k", ls=":", lw=0.8, label="ZVDD as configured")
    ax.set_xlabel("omega (rad/s)")
    ax.set_ylabel("|Q| of the ring (deg)")
    ax.set_title("spectrum of the ring (q about its static equilibrium; Hann, zero-padded)", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    ax = axes[3]
    tu = ident.tuning
    w = np.linspace(0.3 * f.omega_n.value, 2.0 * f.omega_n.value, 600)
    for label, imp, style in (
        ("FIR-DF configured", fir_impulses(ident.settings.fir), "--"),
        (f"FIR-DF retuned (omega_C {tu.fir.omega_c_rad_s:g})", fir_impulses(tu.fir), "-"),
        (f"ZVDD configured ({ident.settings.zvdd.omega_rad_s:g})", zvdd_impulses(ident.settings.zvdd), ":"),
        (f"ZVDD retuned ({tu.zvdd.omega_rad_s:g})", zvdd_impulses(tu.zvdd), "-."),
    ):
        ax.plot(w, [residual_ratio(imp, x) for x in w], style, label=label)
    ax.axvspan(f.omega_n.value * (1 - tu.margin), f.omega_n.value * (1 + tu.margin), color="tab:orange", alpha=0.15)
    ax.axvline(f.omega_n.value, color="tab:red", lw=0.8)
    ax.set_ylim(0, 0.3)
    ax.set_xlabel("omega (rad/s)")
    ax.set_ylabel("residual ratio |W|")
    ax.set_title(f"planners at the identified mode (shaded: ±{100 * tu.margin:.0f} %)", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
