"""Every law on its plant, in lockstep over the virtual bus (docs/design.md, 'Every law, by --law name'):
what the issue asks the rig to show, measured on real runs."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from helpers import NO_PLOT

from canrig.tools.run import session
from canrig.tools.run.config import resolve

SEA_LAWS = ("rise-fir", "rise-zvdd", "rise", "sgc", "ogc", "esc")
PD_TYPE = ("sgc", "ogc", "esc")


@pytest.fixture(scope="module")
def sea_runs(tmp_path_factory):
    """3 s of every SEA law (rise-fir too, so every residual has the same window)."""
    return {
        law: session.run(
            resolve(None, {"plant": "sea", "law": law, "duration_s": 3.0}),
            tmp_path_factory.mktemp(f"sea-{law}"),
            options=NO_PLOT,
        )
        for law in SEA_LAWS
    }


@pytest.fixture(scope="module")
def arm_runs(tmp_path_factory):
    """3 s of atan and tanh, 0.3 s of linear (its spike is in the first 0.1 s)."""
    durations = {"atan": 3.0, "tanh": 3.0, "linear": 0.3}
    return {
        law: session.run(
            resolve(None, {"plant": "arm2", "law": law, "duration_s": d}),
            tmp_path_factory.mktemp(f"arm2-{law}"),
            options=NO_PLOT,
        )
        for law, d in durations.items()
    }


def _cols(outcome):
    res = outcome.result
    data = np.asarray(res.rows)
    return {c: data[:, i] for i, c in enumerate(res.columns)}


@pytest.mark.parametrize("law", SEA_LAWS)
def test_every_sea_law_runs_clean(sea_runs, law):
    out = sea_runs[law]
    m = out.metrics
    assert m["completed"] and m["faults"] == [] and m["frames"]["rejected"] == {}
    j = m["joints"][0]
    assert not j["limit_hit"] and j["peak_torque_nm"] < 20.0
    c = _cols(out)
    assert np.isfinite(c["tau_cmd_nm"]).all()


def test_rise_fir_leaves_less_residual_after_1_6_s_than_every_pd_type_regulator(sea_runs):
    def residual(law):
        c = _cols(sea_runs[law])
        return float(np.ptp(c["q_rad"][c["t_s"] >= 1.6]))

    fir = residual("rise-fir")
    for law in PD_TYPE:
        assert fir < residual(law), law
        assert sea_runs[law].metrics["joints"][0]["motion_end_s"] == 1.6
    assert sea_runs["rise-fir"].metrics["joints"][0]["residual_pp_rad"] == pytest.approx(fir)


def test_shaping_removes_most_of_the_bare_trajectorys_ring(sea_runs):
    def residual(law):
        c = _cols(sea_runs[law])
        return float(np.ptp(c["q_rad"][c["t_s"] >= 1.6]))

    bare = residual("rise")
    assert residual("rise-fir") < bare / 10 and residual("rise-zvdd") < bare / 10


def test_regulators_hold_their_set_point_and_log_their_terms(sea_runs):
    theta_p = 0.6 + 6.7 * math.sin(0.6) / 21.0
    for law in PD_TYPE:
        c = _cols(sea_runs[law])
        assert np.all(c["theta_d_rad"] == pytest.approx(theta_p))
        assert np.all(c["theta_d_dot_rad_s"] == 0.0)
    assert "q_bar_rad" in _cols(sea_runs["esc"]) and "e_rad" in _cols(sea_runs["sgc"])
    assert "e1_rad" in _cols(sea_runs["rise-zvdd"])


def test_esc_newton_counters(sea_runs):
    esc = sea_runs["esc"].metrics["controller"]["esc_newton"]
    assert esc["ticks"] == 3000 and esc["non_converged"] == 0
    assert esc["total_iterations"] >= 3000 and esc["max_iterations"] <= esc["cap"]
    c = _cols(sea_runs["esc"])
    assert c["newton_iterations"].max() == esc["max_iterations"]
    # qb solves G sin qb = K (theta - qb) within the tolerance at every tick
    resid = 6.7 * np.sin(c["q_bar_rad"]) - 21.0 * (c["theta_rad"] - c["q_bar_rad"])
    assert np.max(np.abs(resid)) / (21.0 - 6.7) < 0.001


def test_linear_law_start_up_spike(arm_runs):
    """Paper B, Figs. 6-7: about 66 Nm (joint 1) and 45 Nm (joint 2, over its 20 Nm limit)."""
    out = arm_runs["linear"]
    c = _cols(out)
    first = c["t_s"] < 0.1
    d1, d2 = np.max(np.abs(c["tau1_demand_nm"][first])), np.max(np.abs(c["tau2_demand_nm"][first]))
    assert d1 == pytest.approx(66.0, abs=2.0)
    assert d2 == pytest.approx(45.0, abs=2.0) and d2 > 20.0
    assert np.max(np.abs(c["tau2_cmd_nm"])) == pytest.approx(20.0)  # the limiter clamps it
    j1, j2 = out.metrics["joints"]
    assert not j1["limit_hit"] and j2["limit_hit"]
    assert j2["peak_demand_nm"] == pytest.approx(d2) and j2["peak_torque_nm"] == pytest.approx(20.0)
    assert j1["torque_bound_nm"] is None and j2["torque_bound_nm"] is None
    assert out.metrics["completed"]


@pytest.mark.parametrize("law", ["atan", "tanh"])
def test_saturated_laws_never_command_above_their_bound(arm_runs, law):
    m = arm_runs[law].metrics
    assert m["completed"] and m["faults"] == []
    for j in m["joints"]:
        assert j["torque_bound_nm"] is not None
        assert j["peak_demand_nm"] <= j["torque_bound_nm"] < j["torque_limit_nm"]
        assert not j["limit_hit"]
    assert m["rig"]["saturations"] == {"1": 0, "2": 0}


def test_arm_metrics_are_tracking_metrics(arm_runs):
    m = arm_runs["atan"].metrics
    assert [j["name"] for j in m["joints"]] == ["joint1", "joint2"]
    for j in m["joints"]:
        assert j["target_rad"] is None and j["motion_end_s"] is None and j["residual_pp_rad"] is None
        assert j["settling_time_s"] is not None and j["max_error_after_2s_rad"] < math.radians(1.0)
    assert m["frames"]["received"]["JOINT_POSITION_1"] == m["frames"]["received"]["JOINT_POSITION_2"] == 3000
    assert m["controller"]["torque_bound"]["mode"] == "pointwise"


def _canrig(*args):
    return subprocess.run(
        [sys.executable, "-m", "canrig.tools.cli.main", *args], capture_output=True, text=True, timeout=120
    )


def test_refusal_exits_2_naming_joint_bound_and_limit_and_force_runs_it(tmp_path):
    cfg = tmp_path / "greedy.toml"
    cfg.write_text('[run]\nplant = "arm2"\nlaw = "tanh"\nduration_s = 0.1\n\n[controller.tanh]\nkp = [4.5, 30.0]\n')
    res = _canrig("run", "--config", str(cfg), "--out", str(tmp_path / "refused"))
    assert res.returncode == 2, res.stderr
    line = res.stderr.strip().splitlines()[-1]
    assert "refused to start" in line and "joint 2" in line and "limit 20 Nm" in line
    assert "a-priori torque bound" in line and "joint 1" not in line
    m = json.loads((tmp_path / "refused" / "metrics.json").read_text())
    assert m["ticks"] == 0 and m["faults"][0]["reason"] == "refused"

    res = _canrig("run", "--config", str(cfg), "--force", "--quiet", "--out", str(tmp_path / "forced"))
    assert res.returncode == 0, res.stderr
    m = json.loads((tmp_path / "forced" / "metrics.json").read_text())
    assert m["completed"] and m["controller"]["torque_bound"]["forced"] is True
    assert "force = true" in (tmp_path / "forced" / "config.toml").read_text()


ALL = [("sea", law) for law in SEA_LAWS] + [("arm2", law) for law in ("atan", "tanh", "linear")]


@pytest.mark.parametrize("plant,law", ALL)
def test_every_law_writes_the_same_run_folder_and_repeats_from_its_config(tmp_path, plant, law):
    out = session.run(resolve(None, {"plant": plant, "law": law, "duration_s": 0.2}), tmp_path / "a")
    for name in ("metrics.json", "trace.log", "config.toml", "samples.csv", "plot.png"):
        assert (out.out_dir / name).stat().st_size > 0, name
    m = json.loads((out.out_dir / "metrics.json").read_text())
    nodes = (1,) if plant == "sea" else (1, 2)
    assert [j["node"] for j in m["joints"]] == list(nodes)
    assert m["plant"] == plant and m["law"] == law and m["completed"]
    again = session.run(resolve(out.out_dir / "config.toml"), tmp_path / "b", options=NO_PLOT)
    assert again.metrics["trace_digest"] == m["trace_digest"]


def test_arm_drive_clamps_flags_and_counts_when_the_controller_lets_it(tmp_path):
    """With the controller's own limit above the drive's (50 Nm against 20 Nm on joint 2) the linear
    law's start-up spike reaches drive 2: it clamps to 20 Nm, sets statusword bit 11 and counts it."""
    import can

    from canrig.dbc.codec import get_codec

    cfg = tmp_path / "loose.toml"
    cfg.write_text(
        '[run]\nplant = "arm2"\nlaw = "linear"\nduration_s = 0.1\n\n'
        "[controller.arm2]\ntorque_limit_nm = [120.0, 50.0]\n"
    )
    out = session.run(resolve(cfg), tmp_path / "run", options=NO_PLOT)
    m = out.metrics
    assert m["completed"]
    assert m["rig"]["saturations"]["2"] > 0 and m["rig"]["saturations"]["1"] == 0
    assert not m["joints"][1]["limit_hit"]  # the controller's limiter did not clamp: the drive did
    status = get_codec()["STATUS_2"]
    words = [
        status.decode(bytes(f.data))[0]
        for f in can.LogReader(str(out.out_dir / "trace.log"))
        if f.arbitration_id == status.frame_id
    ]
    assert any(w & 0x0800 for w in words) and not (words[-1] & 0x0800)
