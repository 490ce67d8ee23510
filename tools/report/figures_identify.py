"""The closed-loop check's figure: identification error per shift, residual before and after."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from canrig.tools.report.figures_sea import LABELS
from canrig.tools.report.identify_check import IDENTIFY_LAWS, CheckRow

__all__ = ["identify_figure"]


def identify_figure(path: Path, rows: Sequence[CheckRow]) -> Path:
    """Top: identified against true frequency error (%) and damping error (%); bottom: residual
    after 1.6 s per planner, nominal against identified tuning (log scale)."""
    x = [100.0 * r.shift for r in rows]
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(8, 7.5))
    ax.plot(x, [r.freq_error_pct for r in rows], "o-", label="link frequency error (%)")
    ax.plot(x, [r.zeta_error_pct / 10.0 for r in rows], "s--", label="damping ratio error / 10 (%)")
    ax.axhspan(-2.0, 2.0, color="tab:green", alpha=0.08, label="acceptance ±2 % (ζ: ±20 %)")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_ylim(-2.5, 2.5)
    ax.set_xlabel("link frequency shift (%)")
    ax.set_ylabel("identified vs true (%)")
    ax.set_title("canrig identify on the shifted rigs (true: motor-held mode at the operating point)", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    for law, colour in zip(IDENTIFY_LAWS, ("tab:blue", "tab:orange")):
        label = LABELS.get(law, law)
        bx.semilogy(x, [r.nominal_deg[law] for r in rows], "o--", color=colour, alpha=0.6, label=f"{label}, nominal")
        bx.semilogy(x, [r.retuned_deg[law] for r in rows], "o-", color=colour, label=f"{label}, identified.toml")
    bx.set_xlabel("link frequency shift (%)")
    bx.set_ylabel("residual q pp after 1.6 s (deg)")
    bx.set_title("residual vibration: nominal tuning against the identified one", fontsize=9)
    bx.grid(True, which="both", alpha=0.3)
    bx.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
