"""The closed-loop check of ``canrig identify`` inside ``canrig report``, on a reduced sweep.

The whole pipeline (the report's runs, the identification experiments in the same batch, the
identification from each run's trace, the retuned runs as a second batch, the table, the figure,
the verdicts) on one shift (+30 %) with shortened paper runs; the full sweep runs in ``canrig
report`` itself.
"""

from __future__ import annotations

import re

import canrig.tools.report as report_pkg
from canrig.tools.report import build_report
from canrig.tools.report import plan as plan_mod
from canrig.tools.report.identify_check import CheckRow
from canrig.tools.report.identify_section import check_verdicts


def test_report_runs_the_closed_loop_check(tmp_path, monkeypatch):
    monkeypatch.setattr(plan_mod, "SEA_DURATION_S", 2.0)
    monkeypatch.setattr(plan_mod, "ARM_DURATION_S", 0.5)
    monkeypatch.setattr(plan_mod, "SWEEP_SHIFTS", (0.30,))
    monkeypatch.setattr(report_pkg, "SWEEP_SHIFTS", (0.30,))
    lines: list[str] = []
    text = build_report(tmp_path, workers=2, sweep=True, progress=lines.append).read_text(encoding="utf-8")
    assert "### Identified, then retuned" in text
    rows = re.findall(r"^\| ([+-]\d+) % \| ([\d.]+) \| ([\d.]+) \[", text, flags=re.MULTILINE)
    assert [r[0] for r in rows] == ["+30"]
    for _shift, true_w, ident_w in rows:
        assert abs(float(ident_w) / float(true_w) - 1.0) < 0.02
    assert (tmp_path / "identify_closed_loop.png").stat().st_size > 20_000
    assert "](identify_closed_loop.png)" in text
    assert "**Met.** Retuned, `rise-zvdd` at +30 %" in text
    for name in ("identify-+30pct", "retuned-rise-zvdd-+30pct", "retuned-rise-fir-+30pct"):
        assert (tmp_path / "runs" / name / "metrics.json").exists(), name
    assert any(line.startswith("canrig report: identified") for line in lines)


def _row(shift, f_err, z_err, zv_nom, zv_new):
    return CheckRow(
        shift=shift,
        true_rad_s=10.0,
        identified_rad_s=10.0 * (1 + f_err / 100),
        ci95=(9.9, 10.1),
        freq_error_pct=f_err,
        true_zeta=0.03,
        identified_zeta=0.03 * (1 + z_err / 100),
        zeta_error_pct=z_err,
        nominal_deg={"rise-zvdd": zv_nom, "rise-fir": 0.1},
        retuned_deg={"rise-zvdd": zv_new, "rise-fir": 0.1},
        retuned_own_deg={"rise-zvdd": zv_new, "rise-fir": 0.1},
        retuned_end_s={"rise-zvdd": 1.2, "rise-fir": 1.6},
    )


def test_verdicts_say_not_met_when_the_numbers_miss():
    good = check_verdicts([_row(0.0, 0.1, 1.0, 0.1, 0.1), _row(0.3, -0.5, 5.0, 0.5, 0.04)])
    assert [v.split("**")[1] for v in good[:3]] == ["Met.", "Met.", "Met."]
    bad = check_verdicts([_row(0.0, 2.5, 25.0, 0.1, 0.2), _row(0.3, 0.0, 0.0, 0.5, 0.3)])
    assert [v.split("**")[1] for v in bad[:3]] == ["Not met.", "Not met.", "Not met."]
    assert "`rise-zvdd` at +0 %" in bad[3]
