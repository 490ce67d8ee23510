"""``canrig report``: the plan, and the whole pipeline on shortened runs (runs, figures, report.md)."""

from __future__ import annotations

import dataclasses
import json
import re
import subprocess
import sys

import pytest

from canrig.rig_sim.plants.sea import SeaParams
from canrig.tools.report import build_report
from canrig.tools.report import plan as plan_mod
from canrig.tools.report.plan import SWEEP_LAWS, SWEEP_SHIFTS, build_plan, inertia_for_shift, nominal_link_frequency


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
    assert len([x for x in lines if re.match(r"\[ ?\d+/12\]", x)]) == 12  # 9 + the power stage's 3
    for png in re.findall(r"\]\(([^)]+\.png)\)", text):
        assert (tmp_path / png).stat().st_size > 10_000, png
    assert len(re.findall(r"\]\(([^)]+\.png)\)", text)) == 11
    for key in (
        "## Paper A",
        "## Paper B",
        "### Robustness sweep",
        "## Misprints",
        "`rise-fir`",
        "`atan`",
        "eq. 4 pointwise",
        "1 ms",
        "Coulomb 0.5 Nm",
        "### Paper B on a real power stage (I²t foldback)",
    ):
        assert key in text, key
    verdicts = re.findall(r"- \*\*(Held|Partly held|Did not hold[^.]*)\.\*\*", text)
    assert len(verdicts) == 9
    for name in ("sea-rise-fir", "sea-esc", "arm2-linear", "power-arm2-atan"):
        assert (tmp_path / "runs" / name / "metrics.json").exists()


def test_cli_lists_report():
    res = subprocess.run(
        [sys.executable, "-m", "canrig.tools.cli.main", "report", "--help"], capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 0 and "--out" in res.stdout and "report.md" in res.stdout


# -- the verdicts, read: README's published numbers in, README's published verdicts out -------------
def _sea_rows(**changes):
    from canrig.tools.report.analysis import SeaRow

    table = {  # README "Paper A, SEA, 5 s, nominal plant": rise, settling, overshoot, residual after 1.6 s
        "sgc": (0.311, 3.804, 5.843, 2.247),
        "ogc": (0.331, 4.945, 4.910, 1.840),
        "esc": (0.326, 3.806, 4.684, 2.241),
        "rise-zvdd": (1.034, 1.199, 0.037, 0.077),
        "rise-fir": (1.118, 1.267, 0.202, 0.434),
        "rise": (0.431, None, 10.112, 13.129),
    }
    twists = {"sgc": 0.00, "ogc": 0.05, "esc": 0.09, "rise-zvdd": 0.02, "rise-fir": 0.03, "rise": 0.0}
    rows = {
        law: SeaRow(law, r, s, o, 1.6, res, res, twists[law], 0.0, 5.0, False) for law, (r, s, o, res) in table.items()
    }
    for law, fields in changes.items():
        rows[law] = dataclasses.replace(rows[law], **fields)
    return rows


#: README "Robustness sweep": residual after 1.6 s (deg pp) per shift.
SWEEP = {
    "rise-fir": [3.246, 0.714, 0.489, 0.434, 0.209, 0.077, 0.044, 0.033, 0.027],
    "rise-zvdd": [2.620, 0.626, 0.192, 0.077, 0.104, 0.297, 0.489, 0.588, 0.511],
}
SHIFTS = [-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5]


def test_sea_verdicts_are_the_published_ones():
    from canrig.tools.report.claims import sea_claims

    claims = sea_claims(_sea_rows(), SHIFTS, SWEEP)
    assert [c.verdict for c in claims] == [
        "Partly held",  # inside 0.5 deg from 1.267 s, but 0.434 deg pp remains after 1.6 s
        "Held",  # PD-type rise ~3.5x faster and ring for 3.8-4.9 s
        "Did not hold at the nominal frequency",  # ZVDD 0.077 < FIR-DF 0.434
        "Partly held",  # FIR-DF wins at +20 .. +50 % only
        "Held",  # twists span 0.09 deg <= 0.8
    ]
    assert "+20 %, +30 %, +40 %, +50 %" in claims[3].ours and "ZVDD leaves less at -30 %" in claims[3].ours


@pytest.mark.parametrize(
    "changes,index,verdict",
    [
        ({"rise-fir": {"residual_1p6_deg": 0.05}}, 0, "Held"),
        ({"rise-fir": {"settling_time_s": 1.7}}, 0, "Did not hold"),
        ({"rise-fir": {"settling_time_s": None}}, 0, "Did not hold"),
        ({"sgc": {"rise_time_s": 1.2}}, 1, "Partly held"),
        ({"sgc": {"settling_time_s": 2.0}}, 1, "Partly held"),
        ({"sgc": {"rise_time_s": 1.2, "settling_time_s": 2.0}}, 1, "Did not hold"),
        ({"rise-fir": {"residual_1p6_deg": 0.07}}, 2, "Held"),
        ({"esc": {"final_twist_deg": 0.81}}, 4, "Did not hold"),
    ],
)
def test_a_changed_number_changes_its_verdict(changes, index, verdict):
    from canrig.tools.report.claims import sea_claims

    assert sea_claims(_sea_rows(**changes), SHIFTS, SWEEP)[index].verdict == verdict


def test_sweep_verdict_extremes():
    from canrig.tools.report.claims import sea_claims

    never = {"rise-fir": [1.0] * 9, "rise-zvdd": [0.5] * 9}
    always = {"rise-fir": [0.1] * 9, "rise-zvdd": [0.5] * 9}
    assert sea_claims(_sea_rows(), SHIFTS, never)[3].verdict == "Did not hold"
    assert "never leaves less residual" in sea_claims(_sea_rows(), SHIFTS, never)[3].ours
    assert sea_claims(_sea_rows(), SHIFTS, always)[3].verdict == "Held"


def _arm_rows(changes=None):
    from canrig.tools.report.analysis import ArmRow

    table = {  # README "Paper B, two-link arm, 10 s": settling, overshoot, start demand, peak, bound, printed
        ("linear", 1): (3.710, 0.684, 65.84, 81.01, None, None),
        ("linear", 2): (0.319, 0.415, 44.33, 44.33, None, None),
        ("tanh", 1): (3.814, 0.601, 10.20, 80.92, 113.17, 120.05),
        ("tanh", 2): (0.440, 0.252, 1.23, 5.16, 11.68, 12.74),
        ("atan", 1): (1.695, 0.514, 11.05, 80.87, 116.59, 123.48),
        ("atan", 2): (0.287, 0.381, 2.13, 5.17, 14.25, 15.31),
    }
    rows = {
        key: ArmRow(
            key[0],
            key[1],
            s,
            o,
            0.1,
            0.2,
            d,
            p,
            min(p, 120.0 if key[1] == 1 else 20.0),
            120.0 if key[1] == 1 else 20.0,
            b,
            pr,
            p > (120.0 if key[1] == 1 else 20.0),
        )
        for key, (s, o, d, p, b, pr) in table.items()
    }
    for key, fields in (changes or {}).items():
        rows[key] = dataclasses.replace(rows[key], **fields)
    return rows


def test_arm_verdicts_are_the_published_ones():
    from canrig.tools.report.claims import arm_claims

    claims = arm_claims(_arm_rows())
    assert [c.verdict for c in claims] == ["Held", "Held", "Partly held", "Partly held"]
    assert "does not admit the paper's own gains" in claims[3].ours


@pytest.mark.parametrize(
    "changes,index,verdict",
    [
        ({("linear", 1): {"start_demand_nm": 60.0}}, 0, "Partly held"),
        ({("linear", 2): {"start_demand_nm": 19.0}}, 0, "Did not hold"),
        ({("atan", 2): {"peak_demand_nm": 14.5}}, 1, "Did not hold"),
        ({("atan", 2): {"overshoot_deg": 0.2}}, 2, "Held"),
        ({("atan", 1): {"settling_time_s": None}, ("atan", 2): {"overshoot_deg": 0.5}}, 2, "Partly held"),
        ({("atan", 1): {"printed_bound_nm": 119.0}}, 3, "Held"),
        ({("atan", 1): {"bound_nm": 121.0}}, 3, "Did not hold"),
    ],
)
def test_a_changed_arm_number_changes_its_verdict(changes, index, verdict):
    from canrig.tools.report.claims import arm_claims

    assert arm_claims(_arm_rows(changes))[index].verdict == verdict


# -- README's promise: a faulted run means no report ------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class _FaultingSpec(plan_mod.RunSpec):
    """A run whose rig drops every encoder frame: the controller holds 2 ticks and faults."""

    def doc(self):
        out = super().doc()
        out["run"]["faults"] = ["drop=1@ENCODERS_1"]
        return out


def test_a_faulted_run_means_exit_1_and_no_report(tmp_path, monkeypatch, capsys):
    import canrig.tools.report as report_mod
    from canrig.tools.cli.main import main

    specs = [plan_mod.RunSpec("sea-rise-fir", "sea", "rise-fir", 0.2), _FaultingSpec("sea-sgc", "sea", "sgc", 0.2)]
    monkeypatch.setattr(report_mod, "build_plan", lambda sweep=True: specs)
    code = main(["report", "--out", str(tmp_path), "--workers", "1", "--no-sweep"])
    err = capsys.readouterr().err
    assert code == 1 and "sea-sgc (exit 1)" in err and "sea-rise-fir" not in err.split("did not complete")[-1]
    assert not (tmp_path / "report.md").exists() and not list(tmp_path.glob("*.png"))
    m = json.loads((tmp_path / "runs" / "sea-sgc" / "metrics.json").read_text())
    assert m["faults"][0]["reason"] == "feedback_lost"  # the run itself is kept, for a look


# -- paper B on a real power stage ---------------------------------------------------------------
def test_an_undersized_drive_folds_back_and_the_stock_one_does_not(tmp_path):
    """The linear law for 6 s on the stock arm and on the section's undersized drive: only the
    undersized drive folds joint 1 back (after about 5 s), and the tracking shows it."""
    from canrig.tools.report.execute import execute, load_samples
    from canrig.tools.report.plan import RunSpec
    from canrig.tools.report.power_section import power_row, power_section, power_specs

    small = power_specs(6.0)[0]
    assert small.law == "linear" and small.doc()["rig"]["power"]["continuous_current_a"] == [5.0, 5.0]
    recs = execute([RunSpec("arm2-linear", "arm2", "linear", 6.0), small], tmp_path, workers=2, progress=None)
    assert all(r.exit_code == 0 for r in recs.values())
    stock, under = recs["arm2-linear"].metrics, recs["power-arm2-linear"].metrics
    assert stock["rig"]["foldback_syncs"] == {"1": 0, "2": 0}  # the papers' run stays within the ratings
    assert 0 < stock["rig"]["i2t_peak"]["1"] < 0.2
    s = load_samples(recs["arm2-linear"].out_dir)
    rows = [power_row("linear", j, stock, under, s, 65.8) for j in (1, 2)]
    assert rows[0].foldback_s > 0.1 and rows[0].i2t_peak == 1.0 and rows[0].continuous_nm == 40.0
    assert rows[1].foldback_s == 0.0  # joint 2's stock drive: its 5 ms spike is no I²t load
    assert rows[0].rms_demand_nm > rows[0].continuous_nm
    assert rows[0].rms_error_deg > 2 * rows[0].stock_rms_error_deg
    text = "\n".join(power_section(rows, 6.0))
    assert "| `linear` | 1 | 65.8 |" in text and "12 A peak (96 Nm), 5 A continuous (40 Nm)" in text
    assert "Every law folds joint 1's drive back (`linear` " in text


def test_the_power_reading_follows_the_numbers():
    from canrig.tools.report.power_section import PowerRow, power_section

    def rows(folds, rms):
        return [
            PowerRow(law, 1, 40.0, 66.0, r, 0.04, f, 1.0, 0.2, 9.0, 0.6, 20.0) for law, f, r in zip("abc", folds, rms)
        ]

    assert "No law folds" in "\n".join(power_section(rows([0.0, 0.0, 0.0], [47, 47, 47]), 10))
    assert "Every law folds" in "\n".join(power_section(rows([0.4, 0.5, 0.9], [47, 47, 47]), 10))
    mixed = "\n".join(power_section(rows([0.4, 0.0, 0.9], [47, 30, 47]), 10))
    assert "Time in foldback on joint 1: `a` 0.40 s, `b` 0.00 s, `c` 0.90 s." in mixed
