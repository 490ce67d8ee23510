"""The examples in examples/ run and do what their docstrings say (lockstep, short runs).

Each example law is run as a user runs it, by its file (``--law ./examples/X.py:CLASS``) with its
configuration file, through ``canrig run``; the assertions are on the run folder's metrics, with
bounds taken from what the law is for (each bound's reason is beside it). mypy checks the examples
against the law protocol (``make lint``).
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
from pathlib import Path

import pytest

from canrig.tools.cli.main import main

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
SETTLING_BAND_DEG = 0.5


def _run(tmp_path: Path, *argv: str) -> dict:
    out = tmp_path / "run"
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = main(["run", "--no-plot", *argv, "--out", str(out), "--quiet"])
    assert code == 0, err.getvalue()
    return json.loads((out / "metrics.json").read_text())


def _samples(tmp_path: Path) -> list[dict[str, float]]:
    with open(tmp_path / "run" / "samples.csv", newline="") as fh:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(fh)]


def test_sea_pd_settles_where_the_planner_ends(tmp_path):
    m = _run(
        tmp_path,
        "--config",
        str(EXAMPLES / "sea_pd.toml"),
        "--law",
        f"{EXAMPLES / 'sea_pd.py'}:PDGravity",
        "--duration",
        "3",
    )
    (link,) = m["joints"]
    assert m["completed"] and m["faults"] == []
    # the FIR-DF planner's motion ends at 1.6 s (docs/run-folder.md): a law that follows it settles
    # into the 0.5 deg band by then and stays there
    assert link["settling_time_s"] is not None and link["settling_time_s"] <= link["motion_end_s"] == 1.6
    # the gravity compensation leaves only the motor's Coulomb friction (0.5 Nm against kp = 150
    # Nm/rad: a dead band of 0.19 deg) as a static error
    assert abs(math.degrees(link["steady_state_error_rad"])) < 0.19
    assert link["limit_hit"] is False
    # the law's own columns are in samples.csv and add up to its demand
    for row in _samples(tmp_path)[::250]:
        assert row["pd_nm"] + row["gravity_comp_nm"] == pytest.approx(row["tau_demand_nm"], abs=1e-9)


def test_sea_pd_without_gravity_compensation_sags(tmp_path):
    """The compensation is what holds the link: without it the PD alone must carry G sin(q_d),
    6.7 sin(0.6) = 3.8 Nm, with an error of 3.8 / 150 rad = 1.4 deg."""
    cfg = tmp_path / "no-gravity.toml"
    cfg.write_text((EXAMPLES / "sea_pd.toml").read_text().replace("gravity_nm = 6.7", "gravity_nm = 0.0"))
    m = _run(tmp_path, "--config", str(cfg), "--law", f"{EXAMPLES / 'sea_pd.py'}:PDGravity", "--duration", "3")
    (link,) = m["joints"]
    assert m["completed"]
    assert link["settling_time_s"] is None
    assert math.degrees(link["steady_state_error_rad"]) > 1.0


def test_sea_pd_rejects_a_bad_gain(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[controller.law]\nkp_nm_per_rad = -1.0\n")
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main(
            ["run", "--no-plot", "--config", str(cfg), "--law", f"{EXAMPLES / 'sea_pd.py'}:PDGravity", "--quiet"]
        )
    assert code == 2
    assert "kp_nm_per_rad" in err.getvalue() and "must be > 0" in err.getvalue() and str(cfg) in err.getvalue()


def test_arm_computed_torque_tracks(tmp_path):
    m = _run(
        tmp_path,
        "--config",
        str(EXAMPLES / "arm_computed_torque.toml"),
        "--law",
        f"{EXAMPLES / 'arm_computed_torque.py'}:ComputedTorque",
        "--duration",
        "3",
    )
    assert m["completed"] and m["plant"] == "arm2"
    for joint in m["joints"]:
        # e'' + 40 e' + 400 e = 0 (wn = 20 rad/s, critically damped) with an exact model: the
        # initial error is gone within a few 1/wn = 50 ms, a settling time well under 0.5 s
        assert joint["settling_time_s"] is not None and joint["settling_time_s"] < 0.5, joint
        # afterwards the joint stays inside a tenth of the 0.5 deg settling band
        assert math.degrees(joint["max_error_after_2s_rad"]) < SETTLING_BAND_DEG / 10, joint
    # no a-priori bound: the initial error asks joint 1 for more than its 120 Nm, which the
    # limiter clamps (the guarantee around any law)
    j1 = m["joints"][0]
    assert j1["limit_hit"] is True and j1["peak_torque_nm"] == pytest.approx(j1["torque_limit_nm"])


def _blocks(page: Path, lang: str) -> list[str]:
    text = page.read_text(encoding="utf-8")
    return [b.split("\n```", 1)[0] for b in text.split(f"```{lang}\n")[1:]]


def test_the_own_controller_page_runs_as_written(tmp_path, monkeypatch):
    """The law file and configuration of docs/own-controller.md, saved as the page says, give the
    lockstep output the page shows (same lines, same digest): a reader who copies them gets it."""
    page = ROOT / "docs" / "own-controller.md"
    (law,) = [b for b in _blocks(page, "python") if "class PD:" in b]
    (config,) = [b for b in _blocks(page, "toml") if "[controller.law]" in b]
    (tmp_path / "my_pd.py").write_text(law)
    (tmp_path / "config.toml").write_text(config)
    monkeypatch.chdir(tmp_path)
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        assert (
            main(["run", "--no-plot", "--law", "./my_pd.py:PD", "--config", "config.toml", "--out", "runs/lockstep"])
            == 0
        )
    printed = out.getvalue().splitlines()
    shown = page.read_text(encoding="utf-8").splitlines()
    start = shown.index(printed[0])
    # the run's lines up to its metrics (the compute times that follow are the machine's)
    assert shown[start : start + 4] == printed[:4]
