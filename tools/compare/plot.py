"""``compare.png``: every law's position, error and commanded torque, overlaid (one column per joint)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from canrig.tools.run.metrics import SETTLING_BAND_RAD

__all__ = ["plot_compare"]

#: The error axis is logarithmic: smaller errors are drawn at this floor (deg).
_ERROR_FLOOR_DEG = 1e-3


def plot_compare(runs: Sequence[Any], joints: Sequence[Any], path: str | Path, title: str) -> None:
    """Write the overlay of *runs* (:class:`canrig.tools.compare.table.LawRun`) to *path*.

    Rows: position with the reference (dashed, black; the same for every law), the error's
    magnitude on a log scale (degrees, with the 0.5 deg settling band: where a law settles and how
    much it still vibrates), commanded torque (the limit dotted when a law comes within half of it).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ncol = len(joints)
    fig, axes = plt.subplots(3, ncol, figsize=(7.5 * ncol, 8.4), sharex=True, squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for c, joint in enumerate(joints):
        pos_ax, err_ax, tq_ax = axes[0][c], axes[1][c], axes[2][c]
        ref_drawn = False
        peak_nm = 0.0
        for n, run in enumerate(runs):
            curve = run.curves.get(joint.name)
            if curve is None:
                continue
            color = colors[n % len(colors)]
            label = run.law + ("" if run.exit_code == 0 else f" ({run.status.split(':')[0]})")
            t = curve["t_s"]
            if not ref_drawn:
                pos_ax.plot(t, curve["reference_rad"], "k--", lw=0.9, label="reference", zorder=5)
                ref_drawn = True
            pos_ax.plot(t, curve["position_rad"], color=color, lw=1.2, label=label)
            err_deg = np.degrees(np.abs(curve["error_rad"]))
            err_ax.plot(t, np.maximum(err_deg, _ERROR_FLOOR_DEG), color=color, lw=1.0, label=label)
            tq_ax.plot(t, curve["torque_nm"], color=color, lw=1.0, label=label)
            finite = np.abs(curve["torque_nm"][np.isfinite(curve["torque_nm"])])
            peak_nm = max(peak_nm, float(finite.max()) if finite.size else 0.0)
        err_ax.set_yscale("log")
        err_ax.axhline(math.degrees(SETTLING_BAND_RAD), color="k", lw=0.6, ls=":")
        err_ax.text(
            0.995,
            math.degrees(SETTLING_BAND_RAD),
            "settling band",
            ha="right",
            va="bottom",
            fontsize=7,
            transform=err_ax.get_yaxis_transform(),
        )
        limit = joint.torque_limit_nm
        if peak_nm >= 0.5 * limit:  # the limit lines only where a law comes near them
            for sign in (1, -1):
                tq_ax.axhline(sign * limit, color="k", lw=0.6, ls=":")
        pos_ax.set_title(f"{joint.name} (node {joint.node})", fontsize=10)
        pos_ax.set_ylabel("position (rad)")
        err_ax.set_ylabel("|reference − position| (deg)")
        tq_ax.set_ylabel(f"torque command (Nm, limit {limit:g})")
        tq_ax.set_xlabel("time (s)")
        for ax in (pos_ax, err_ax, tq_ax):
            ax.grid(True, alpha=0.3)
        pos_ax.legend(loc="best", fontsize=8)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
