"""Plots of a run: positions against their references, motor trajectory, torques."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

__all__ = ["MAX_POINTS", "plot_run"]

#: Points per curve beyond which a long run is plotted as a min/max envelope (every bucket of
#: samples drawn as its lowest and highest value), read from disk chunk by chunk.
MAX_POINTS = 200_000


def _table(columns: Sequence[str], rows: Any) -> np.ndarray:
    """The sample table to draw: every row, or for long streamed runs its min/max envelope
    (2 rows per bucket: each column's minimum and maximum; time: the bucket's first)."""
    if not hasattr(rows, "chunks"):
        return np.asarray(rows, dtype=float)
    n = len(rows)
    if n <= MAX_POINTS:
        return rows.array()
    bucket = -(-n // (MAX_POINTS // 2))
    it = list(columns).index("t_s")
    parts = []
    for chunk in rows.chunks(bucket * 256):
        m = len(chunk) // bucket * bucket
        blocks = [chunk[:m].reshape(-1, bucket, chunk.shape[1])] if m else []
        if m < len(chunk):
            blocks.append(chunk[m:].reshape(1, -1, chunk.shape[1]))
        for b in blocks:
            lo, hi = b.min(axis=1), b.max(axis=1)
            lo[:, it] = hi[:, it] = b[:, 0, it]
            parts.append(np.stack([lo, hi], axis=1).reshape(-1, chunk.shape[1]))
    return np.concatenate(parts)


def plot_run(columns: Sequence[str], rows: Any, joints: Sequence[Any], path: str | Path, title: str) -> None:
    """Write ``plot.png``: link/joint positions and targets, motor theta and theta_d (if the
    application logs them), and torque demand/command with the limit.

    :param rows: a sequence of rows, or a :class:`canrig.tools.run.samples.SampleStream` (long runs
        are drawn as a min/max envelope of at most :data:`MAX_POINTS` points per curve).
    """
    if not len(rows):
        return
    data = _table(columns, rows)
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
    # margins fixed in inches rather than fig.tight_layout(), which measures every tick label and
    # cost a third of the plot's time (0.31 -> 0.20 s of CPU a plot of a 5 s SEA run, side by side)
    w, h = fig.get_figwidth(), fig.get_figheight()
    fig.subplots_adjust(left=0.85 / w, right=1 - 0.2 / w, top=1 - 0.35 / h, bottom=0.5 / h, hspace=0.1)
    fig.savefig(path, dpi=110)
    plt.close(fig)
