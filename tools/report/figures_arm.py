"""Paper B's figures (Liu et al. 2009) from our runs: Figs. 2-7 (tracking, errors, torques per joint)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

__all__ = ["LABELS", "error_figure", "torque_figure", "tracking_figure"]

LABELS = {"atan": "atan (eq. 20, proposed)", "tanh": "tanh (eq. 22, [10])", "linear": "linear (eq. 21, [3])"}
_STYLE = {"atan": "-", "tanh": "--", "linear": ":"}


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def tracking_figure(path: Path, s: Mapping[str, np.ndarray], joint: int, number: int, law: str = "atan") -> Path:
    """Figs. 2-3: reference and position of one joint under the proposed law."""
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(s["t_s"], np.degrees(s[f"q{joint}_ref_rad"]), "--", label=f"q_d{joint}")
    ax.plot(s["t_s"], np.degrees(s[f"q{joint}_rad"]), label=f"q{joint} ({LABELS[law]})")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("deg")
    ax.set_title(f"Fig. {number}: joint {joint} tracking")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    return _save(fig, path)


def error_figure(
    path: Path, samples: Mapping[str, Mapping[str, np.ndarray]], order: Sequence[str], joint: int, number: int
) -> Path:
    """Figs. 4-5: tracking error of one joint for every law (full run and the first 3 s)."""
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(8, 6.5))
    for law in order:
        s = samples[law]
        e = np.degrees(s[f"e{joint}_rad"])
        ax.plot(s["t_s"], e, _STYLE.get(law, "-"), label=LABELS.get(law, law))
        early = s["t_s"] <= 3.0
        bx.plot(s["t_s"][early], e[early], _STYLE.get(law, "-"), label=LABELS.get(law, law))
    ax.set_title(f"Fig. {number}: joint {joint} tracking error e = q_d - q")
    for a in (ax, bx):
        a.set_ylabel("deg")
        a.grid(True, alpha=0.3)
        a.axhline(0.0, color="k", lw=0.5)
    bx.set_xlabel("time (s)")
    ax.legend(fontsize=8)
    return _save(fig, path)


def torque_figure(
    path: Path,
    samples: Mapping[str, Mapping[str, np.ndarray]],
    order: Sequence[str],
    joint: int,
    number: int,
    limit_nm: float,
    bounds: Mapping[str, float | None],
) -> Path:
    """Figs. 6-7: what each law asked of one joint (demand, before the limiter), with the drive
    limit and each saturated law's a-priori bound; the lower panel zooms on the first 50 ms."""
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(8, 6.5))
    for law in order:
        s = samples[law]
        d = s[f"tau{joint}_demand_nm"]
        ax.plot(s["t_s"], d, _STYLE.get(law, "-"), label=LABELS.get(law, law))
        early = s["t_s"] <= 0.05
        bx.plot(s["t_s"][early], d[early], _STYLE.get(law, "-"), label=LABELS.get(law, law))
        c = s[f"tau{joint}_cmd_nm"]
        if np.any(np.abs(c - d) > 1e-9):
            bx.plot(
                s["t_s"][early],
                c[early],
                _STYLE.get(law, "-"),
                lw=2.5,
                alpha=0.4,
                label=f"{law}: command after the limiter",
            )
    for a in (ax, bx):
        for sign in (1, -1):
            a.axhline(sign * limit_nm, color="r", lw=0.8, ls="--")
        for law, b in bounds.items():
            if b is not None:
                label = f"{law}: a-priori bound {b:.1f} Nm" if a is bx else None
                a.axhline(b, color="grey", lw=0.6, ls=":", label=label)
        a.set_ylabel("Nm")
        a.grid(True, alpha=0.3)
    ax.set_title(
        f"Fig. {number}: joint {joint} torque demand (red: drive limit {limit_nm:g} Nm; grey: a-priori bounds)",
        fontsize=10,
    )
    bx.set_xlabel("time (s)")
    bx.legend(fontsize=8)
    return _save(fig, path)
