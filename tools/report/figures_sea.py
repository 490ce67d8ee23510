"""Paper A's figures (Yin et al. 2018) from our runs: Figs. 7, 8, 9, 11, and the robustness sweep."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from canrig.firmware_py.plan.fir import FirParams, fir_impulses
from canrig.firmware_py.plan.shaper import ImpulseShaper, residual_ratio
from canrig.firmware_py.plan.trajectory import BangBangTrajectory, BaseTrajectoryParams
from canrig.firmware_py.plan.zvdd import ZvddParams, zvdd_impulses

__all__ = ["LABELS", "fig7", "fig8", "fig9", "fig11", "sweep_figure"]

#: Legend names: paper A's, with ours in brackets.
LABELS = {
    "sgc": "SGC",
    "ogc": "OGC",
    "esc": "ESC",
    "rise-zvdd": "IS (ZVDD + RISE)",
    "rise-fir": "PC (FIR-DF + RISE)",
    "rise": "RISE, unshaped (ours)",
}
_STYLE = {"sgc": ":", "ogc": "-.", "esc": "--", "rise-zvdd": "-", "rise-fir": "-", "rise": "-"}
_WIDTH = {"rise-fir": 1.8}
_ALPHA = {"rise": 0.35}


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fig7(
    path: Path, fir: FirParams, zvdd: ZvddParams, traj: BaseTrajectoryParams, motor_target_rad: float, link_rad_s: float
) -> Path:
    """``|W(phi)|`` against omega (FIR-DF, raw and normalised; ZVDD for comparison) and the motor
    trajectory before and after filtering."""
    w = np.linspace(0.0, 50.0, 2001)
    imp = fir_impulses(fir)
    raw = fir_impulses(fir, normalise=False)
    zv = zvdd_impulses(zvdd)
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(8, 7))
    ax.plot(w, [residual_ratio(imp, x) for x in w], label="FIR-DF |W|, normalised (ours)")
    ax.plot(w, [residual_ratio(raw, x) for x in w], "--", lw=0.8, label="FIR-DF |W|, coefficients as printed")
    ax.plot(w, [residual_ratio(zv, x) for x in w], ":", label=f"ZVDD at {zvdd.omega_rad_s:g} rad/s")
    ax.axhline(0.05, color="k", lw=0.6, ls="--")
    ax.axvspan(
        0.7 * link_rad_s, 1.5 * link_rad_s, color="tab:orange", alpha=0.12, label="link frequency, sweep -30 % .. +50 %"
    )
    ax.axvline(link_rad_s, color="tab:orange", lw=0.8)
    ax.set_xlabel("omega (rad/s)")
    ax.set_ylabel("|W(phi)|, residual ratio")
    ax.set_ylim(0, 1.1)
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    ax.set_title("Fig. 7: amplitude response of the FIR-DF (N = 8, Tp = 1 s) and the motor trajectory")
    base = BangBangTrajectory(0.0, motor_target_rad, traj.accel_time_s)
    t = np.linspace(0.0, 2.0, 801)
    for name, train, style in (
        ("base trajectory (eq. 37)", ((1.0, 0.0),), "--"),
        ("FIR-DF filtered", imp, "-"),
        ("ZVDD shaped", zv, ":"),
    ):
        sh = ImpulseShaper(base, train, base.duration_s)
        bx.plot(t, [sh(x)[0] for x in t], style, label=name)
    bx.set_xlabel("time (s)")
    bx.set_ylabel("theta_d (rad)")
    bx.legend(fontsize=8, loc="lower right")
    bx.grid(True, alpha=0.3)
    return _save(fig, path)


def _per_law(
    path: Path,
    samples: Mapping[str, Mapping[str, np.ndarray]],
    order: Sequence[str],
    values,
    ylabel: str,
    title: str,
    hline: float | None = None,
    zoom_deg: float | None = None,
) -> Path:
    """One curve per law; with *zoom_deg*, a second panel from 1.2 s on, +/- zoom_deg about the
    final value of the proposed controller (where the residuals live)."""
    rows = 2 if zoom_deg is not None else 1
    fig, axes = plt.subplots(rows, 1, figsize=(8, 4.2 * rows), squeeze=False)
    for n, ax in enumerate(axes[:, 0]):
        for law in order:
            s = samples[law]
            t, y = s["t_s"], values(s)
            if n == 1:
                keep = t >= 1.2
                t, y = t[keep], y[keep]
            ax.plot(
                t,
                y,
                _STYLE.get(law, "-"),
                lw=_WIDTH.get(law, 1.1),
                alpha=_ALPHA.get(law, 1.0),
                label=LABELS.get(law, law),
            )
        if hline is not None:
            ax.axhline(hline, color="k", lw=0.6, ls="--")
        ax.axvline(1.6, color="grey", lw=0.6, ls=":")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        if n == 1:
            assert zoom_deg is not None  # the second panel exists only with a zoom
            centre = float(values(samples["rise-fir"])[-1]) if "rise-fir" in samples else 0.0
            ax.set_ylim(centre - zoom_deg, centre + zoom_deg)
            ax.set_title(f"from 1.2 s, +/-{zoom_deg:g} deg", fontsize=9)
    axes[0, 0].set_title(title)
    axes[0, 0].legend(fontsize=8, loc="lower right")
    axes[-1, 0].set_xlabel("time (s)")
    return _save(fig, path)


def fig8(path: Path, samples, order, target_rad: float) -> Path:
    """Link position q of every controller."""
    return _per_law(
        path,
        samples,
        order,
        lambda s: np.degrees(s["q_rad"]),
        "q (deg)",
        "Fig. 8: link position (dotted line: 1.6 s, end of the FIR-DF motion)",
        hline=math.degrees(target_rad),
        zoom_deg=1.5,
    )


def fig9(path: Path, samples, order) -> Path:
    """Twist phi = theta - q of every controller."""
    return _per_law(
        path,
        samples,
        order,
        lambda s: np.degrees(s["theta_rad"] - s["q_rad"]),
        "phi = theta - q (deg)",
        "Fig. 9: spring twist",
        zoom_deg=1.5,
    )


def fig11(path: Path, samples, order) -> Path:
    """Motor torque command of every controller."""
    return _per_law(path, samples, order, lambda s: s["tau_cmd_nm"], "tau_m (Nm)", "Fig. 11: motor torque")


def sweep_figure(
    path: Path, shifts: Sequence[float], residual_deg: Mapping[str, Sequence[float]], nominal_rad_s: float
) -> Path:
    """Residual vibration after 1.6 s against the link-frequency shift, per planner (log scale)."""
    fig, ax = plt.subplots(figsize=(8, 4.5))
    x = [100.0 * s for s in shifts]
    for law, values in residual_deg.items():
        ax.semilogy(x, values, "o-", label=LABELS.get(law, law))
    ax.set_xlabel(f"link frequency shift (%) from {nominal_rad_s:.2f} rad/s (link inertia scaled)")
    ax.set_ylabel("residual q peak-to-peak after 1.6 s (deg)")
    ax.set_title("Robustness sweep: residual vibration per planner")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)
