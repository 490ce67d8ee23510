"""Plots of a run: positions against their references, motor trajectory, torques."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["plot_run"]


def plot_run(columns: Sequence[str], rows: Sequence[tuple], joints: Sequence[Any], path: str | Path,
             title: str) -> None:
    """Write ``plot.png``: link/joint positions and targets, motor theta and theta_d (if the
    application logs them), and torque demand/command with the limit."""
    if not rows:
        return
    data = np.asarray(rows, dtype=float)
    col = {c: i for i, c in enumerate(columns)}
    t = data[:, col["t_s"]]
    has_motor = "theta_rad" in col and "theta_d_rad" in col
    n = 3 if has_motor else 2
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.6 * n), sharex=True)
    ax = axes[0]
    for j in joints:
        ax.plot(t, data[:, col[j.position_col]], label=f"{j.name} position")
        ax.plot(t, data[:, col[j.reference_col]], "--", label=f"{j.name} target")
    ax.set_ylabel("rad")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(True, alpha=0.3)
    ax.set_title(title)
    if has_motor:
        ax = axes[1]
        ax.plot(t, data[:, col["theta_rad"]], label="motor theta")
        ax.plot(t, data[:, col["theta_d_rad"]], "--", label="theta_d (planner)")
        ax.set_ylabel("rad")
        ax.legend(loc="lower right", fontsize=8)
        ax.grid(True, alpha=0.3)
    ax = axes[-1]
    for j in joints:
        ax.plot(t, data[:, col[j.demand_col]], alpha=0.5, label=f"{j.name} demand")
        ax.plot(t, data[:, col[j.command_col]], label=f"{j.name} command")
        ax.axhline(j.torque_limit_nm, color="k", lw=0.6, ls=":")
        ax.axhline(-j.torque_limit_nm, color="k", lw=0.6, ls=":")
    ax.set_ylabel("Nm")
    ax.set_xlabel("time (s)")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
