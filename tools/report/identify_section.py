"""The closed-loop check's part of ``report.md``: the table, the figure, and whether it is done."""

from __future__ import annotations

from collections.abc import Sequence

from canrig.tools.report.identify_check import CheckRow
from canrig.tools.report.markdown import table

__all__ = ["FREQ_TOL_PCT", "ZETA_TOL_PCT", "check_verdicts", "identify_section"]

#: Acceptance of issue 13: identified frequency within 2 %, damping ratio within 20 %.
FREQ_TOL_PCT = 2.0
ZETA_TOL_PCT = 20.0


def check_table(rows: Sequence[CheckRow]) -> str:
    out = []
    for r in rows:
        out.append(
            [
                f"{100 * r.shift:+.0f} %",
                f"{r.true_rad_s:.4f}",
                f"{r.identified_rad_s:.4f} [{r.ci95[0]:.4f}, {r.ci95[1]:.4f}]",
                f"{r.freq_error_pct:+.3f} %",
                f"{r.true_zeta:.4f}",
                f"{r.identified_zeta:.4f}",
                f"{r.zeta_error_pct:+.2f} %",
                f"{r.nominal_deg['rise-zvdd']:.3f}",
                f"{r.retuned_deg['rise-zvdd']:.3f}",
                f"{r.retuned_own_deg['rise-zvdd']:.3f} ({r.retuned_end_s['rise-zvdd']:.2f} s)",
                f"{r.nominal_deg['rise-fir']:.3f}",
                f"{r.retuned_deg['rise-fir']:.3f}",
            ]
        )
    return table(
        [
            "shift",
            "true ω (rad/s)",
            "identified ω [95 % CI]",
            "ω error",
            "true ζ",
            "identified ζ",
            "ζ error",
            "`rise-zvdd` nominal (° pp)",
            "`rise-zvdd` retuned (° pp)",
            "`rise-zvdd` retuned after its own motion end (° pp)",
            "`rise-fir` nominal (° pp)",
            "`rise-fir` retuned (° pp)",
        ],
        out,
    )


def check_verdicts(rows: Sequence[CheckRow]) -> list[str]:
    """The acceptance of issue 13, item by item, as report lines."""
    freq_ok = all(abs(r.freq_error_pct) < FREQ_TOL_PCT for r in rows)
    zeta_ok = all(abs(r.zeta_error_pct) < ZETA_TOL_PCT for r in rows)
    worst_f = max(rows, key=lambda r: abs(r.freq_error_pct))
    worst_z = max(rows, key=lambda r: abs(r.zeta_error_pct))
    lines = [
        f"- **{'Met' if freq_ok else 'Not met'}.** Identified link frequency within {FREQ_TOL_PCT:g} % of the "
        f"rig's true one on every rig: worst {worst_f.freq_error_pct:+.3f} % at {100 * worst_f.shift:+.0f} %.",
        f"- **{'Met' if zeta_ok else 'Not met'}.** Damping ratio within {ZETA_TOL_PCT:g} %: worst "
        f"{worst_z.zeta_error_pct:+.2f} % at {100 * worst_z.shift:+.0f} %.",
    ]
    at30 = [r for r in rows if round(r.shift * 100) == 30]
    if at30:
        r = at30[0]
        ratio = r.retuned_deg["rise-zvdd"] / r.nominal_deg["rise-zvdd"]
        lines.append(
            f"- **{'Met' if ratio < 0.5 else 'Not met'}.** Retuned, `rise-zvdd` at +30 % leaves "
            f"{r.retuned_deg['rise-zvdd']:.3f}° after 1.6 s against {r.nominal_deg['rise-zvdd']:.3f}° with the "
            f"nominal tuning ({100 * ratio:.0f} %; the target is under 50 %)."
        )
    worse = [
        f"`{law}` at {100 * r.shift:+.0f} % ({r.nominal_deg[law]:.3f}° → {r.retuned_deg[law]:.3f}°)"
        for r in rows
        for law in r.nominal_deg
        if r.retuned_deg[law] > r.nominal_deg[law] * 1.05
    ]
    lines.append("- Where retuning did not help: " + ("; ".join(worse) + "." if worse else "nowhere (within 5 %)."))
    return lines


def identify_section(rows: Sequence[CheckRow], figure: str, lines_before: Sequence[str]) -> list[str]:
    """The section's markdown lines."""
    return [
        "### Identified, then retuned: the closed-loop check of `canrig identify`",
        "",
        *lines_before,
        "",
        check_table(rows),
        "",
        f"![Closed-loop check]({figure})",
        "",
        *check_verdicts(rows),
        "",
    ]
