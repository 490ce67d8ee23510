"""``canrig report``: the plan, and the whole pipeline on shortened runs (runs, figures, report.md)."""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys

import pytest

from rig_sim.plants.sea import SeaParams
from tools.report import build_report
from tools.report import plan as plan_mod
from tools.report.plan import SWEEP_LAWS, SWEEP_SHIFTS, build_plan, inertia_for_shift, nominal_link_frequency


def test_plan_covers_every_law_and_the_sweep():
    runs = build_plan()
    names = [r.name for r in runs]
    assert len(names) == len(set(names)) == 6 + 3 + len(SWEEP_LAWS) * (len(SWEEP_SHIFTS) - 1)
    assert {r.law for r in runs if r.plant == "sea"} == {"sgc", "ogc", "esc", "rise-zvdd", "rise-fir", "rise"}
    assert {r.law for r in runs if r.plant == "arm2"} == {"atan", "tanh", "linear"}
    assert min(SWEEP_SHIFTS) == -0.30 and max(SWEEP_SHIFTS) == 0.50


@pytest.mark.parametrize("shift", SWEEP_SHIFTS)
def test_sweep_inertia_moves_the_link_frequency_by_the_shift(shift):
    p = SeaParams()
    w0 = nominal_link_frequency(p)
    moved = dataclasses.replace(p, link_inertia_kg_m2=inertia_for_shift(shift, p))
    assert nominal_link_frequency(moved) == pytest.approx(w0 * (1 + shift), rel=1e-12)
    assert w0 == pytest.approx(11.52, abs=0.01)


def test_whole_pipeline_on_short_runs(tmp_path, monkeypatch):
    monkeypatch.setattr(plan_mod, "SEA_DURATION_S", 2.0)
    monkeypatch.setattr(plan_mod, "ARM_DURATION_S", 0.5)
    lines: list[str] = []
    path = build_report(tmp_path, workers=2, sweep=False, progress=lines.append)
    text = path.read_text(encoding="utf-8")
    assert len([x for x in lines if re.match(r"\[ ?\d+/9\]", x)]) == 9
    for png in re.findall(r"\]\(([^)]+\.png)\)", text):
        assert (tmp_path / png).stat().st_size > 10_000, png
    assert len(re.findall(r"\]\(([^)]+\.png)\)", text)) == 11
    for key in ("## Paper A", "## Paper B", "### Robustness sweep", "## Misprints", "`rise-fir`", "`atan`",
                "eq. 4 pointwise", "1 ms", "Coulomb 0.5 Nm"):
        assert key in text, key
    verdicts = re.findall(r"- \*\*(Held|Partly held|Did not hold[^.]*)\.\*\*", text)
    assert len(verdicts) == 9
    for name in ("sea-rise-fir", "sea-esc", "arm2-linear"):
        assert (tmp_path / "runs" / name / "metrics.json").exists()


def test_cli_lists_report():
    res = subprocess.run([sys.executable, "-m", "tools.cli.main", "report", "--help"], capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 0 and "--out" in res.stdout and "report.md" in res.stdout
