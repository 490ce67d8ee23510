"""Plug-in laws and references (firmware_py/laws/protocol.py, plan/references.py) run through the
same registry as the papers' laws: a law in its own file runs, logs its columns, records its source
hash, replays IDENTICAL and DIVERGES after a gain change; its Params are validated like every
table; and what canrig guarantees around any law holds: a law that raises or returns NaN or
infinity is a safe stop (exit 1) naming the law, the tick and the exception, one that asks for ten
times the limit is clamped (exit 0)."""

from __future__ import annotations

import csv
import hashlib
import json
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from helpers import NO_PLOT

from canrig.dbc import message
from canrig.runtime.configfile import ConfigError
from canrig.tools.replay.engine import replay_trace
from canrig.tools.run import session
from canrig.tools.run.config import resolve

LAWS = Path(__file__).parent / "data" / "laws"
PD = f"{LAWS / 'pd.py'}:PD"
BAD = LAWS / "misbehaving.py"


def _run(tmp_path: Path, config: Path | None = None, **overrides):
    out = tmp_path / "run"
    outcome = session.run(resolve(config, {"duration_s": 0.5, **overrides}), out, options=NO_PLOT)
    return outcome, json.loads((out / "metrics.json").read_text()), out


def _columns(out: Path) -> dict[str, list[float]]:
    with open(out / "samples.csv", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    return {name: [float(r[i]) for r in rows[1:]] for i, name in enumerate(rows[0])}


def test_a_plugin_law_runs_logs_its_columns_and_records_its_source(tmp_path):
    outcome, m, out = _run(tmp_path, law=PD, duration_s=2.0)
    assert outcome.exit_code == 0 and m["completed"] and m["law"] == PD
    cols = _columns(out)
    assert "e_rad" in cols and len(cols["e_rad"]) == 2000
    assert abs(cols["q_rad"][-1] - 0.6) < 0.05  # PD + gravity brings the link to its target
    doc = tomllib.loads((out / "config.toml").read_text())
    assert doc["run"]["law"] == PD and doc["run"]["law_source"] == str((LAWS / "pd.py").resolve())
    assert doc["run"]["law_source_sha256"] == hashlib.sha256((LAWS / "pd.py").read_bytes()).hexdigest()
    assert doc["controller"]["law"] == {"kp": 8.0, "kd": 1.8, "gravity_nm": 6.7}
    compute = m["law_compute"]["compute_us"]
    assert compute["n"] == 2000 and 0 < compute["p50"] <= compute["p99"] <= compute["max"]


def test_a_plugin_laws_trace_replays_identical_and_a_gain_change_diverges(tmp_path):
    outcome, _m, out = _run(tmp_path, law=PD)
    assert outcome.exit_code == 0
    assert replay_trace(out / "trace.log").identical
    cfg = tmp_path / "changed.toml"
    cfg.write_text((out / "config.toml").read_text().replace("kp = 8.0", "kp = 8.5"))
    report = replay_trace(out / "trace.log", cfg)
    assert not report.identical and report.divergences


def test_the_papers_laws_carry_no_source_hash(tmp_path):
    r = resolve(None, {"law": "sgc"})
    assert r.run.law_source == "" and r.run.law_source_sha256 == ""
    assert r.controller.law_cls.__module__ == "canrig.firmware_py.laws.paper_a"


def test_plugin_params_are_validated_naming_file_line_and_key(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(f'[run]\nlaw = "{PD}"\n\n[controller.law]\nkd = 1.0\nkp = -1.0\n')
    with pytest.raises(ConfigError) as exc:
        resolve(cfg)
    assert str(exc.value).startswith(f"{cfg}:6: controller.law.kp = -1.0: must be > 0")
    cfg.write_text(f'[run]\nlaw = "{PD}"\n\n[controller.law]\nki = 1.0\n')
    with pytest.raises(
        ConfigError, match=r"c\.toml:5: unknown key controller\.law\.ki \(valid keys of \[controller\.law\]"
    ):
        resolve(cfg)


def test_law_spec_errors_are_config_errors_naming_the_line(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(f'[run]\nplant = "arm2"\nlaw = "{PD}"\n')
    with pytest.raises(ConfigError, match=r"c\.toml:3: run\.law = .*written for plant sea, not arm2"):
        resolve(cfg)
    cfg.write_text('[run]\nlaw = "./no_such_law.py:PD"\n')
    with pytest.raises(
        ConfigError, match=r"c\.toml:2: run\.law: law './no_such_law\.py:PD': no file ./no_such_law\.py"
    ):
        resolve(cfg)
    with pytest.raises(ConfigError, match=r"run\.planner = 'fir': plant arm2 has no planner"):
        resolve(None, {"plant": "arm2", "planner": "fir"})
    with pytest.raises(ConfigError, match=r"either run\.planner or run\.reference"):
        resolve(None, {"law": PD, "planner": "none", "reference": f"{LAWS / 'references.py'}:LinkSine"})


@pytest.mark.parametrize(
    "cls,what",
    [
        ("Raises", "update() raised ZeroDivisionError: the user's bug"),
        ("ReturnsNan", "update() returned nan (not finite)"),
        ("ReturnsInf", "update() returned inf (not finite)"),
    ],
)
def test_a_failing_law_is_a_safe_stop_naming_law_tick_and_exception(tmp_path, cls, what):
    spec = f"{BAD}:{cls}"
    outcome, m, out = _run(tmp_path, law=spec)
    assert outcome.exit_code == 1 and not m["completed"]
    fault = m["faults"][0]
    assert fault["reason"] == "internal_error" and fault["tick"] == 100
    assert f"law {spec} at tick 100: {what}" in fault["detail"]
    assert m["ticks"] == 100  # tick 100's demand never left
    torques = [line for line in (out / "trace.log").read_text().splitlines() if " 201#" in line]
    # the safe stop: 100 commands computed (ticks 0-99), then one zero torque before the shut-down
    last = message("TORQUE_COMMAND_1").decode(bytes.fromhex(torques[-1].split("#")[1].split()[0]))
    assert len(torques) == 101 and last["target_torque"] == 0.0


def test_a_law_asking_for_ten_times_the_limit_is_clamped(tmp_path):
    outcome, m, out = _run(tmp_path, law=f"{BAD}:Greedy")
    assert outcome.exit_code == 0 and m["completed"]
    joint = m["joints"][0]
    assert joint["peak_demand_nm"] == 200.0 and joint["peak_torque_nm"] == 20.0 and joint["limit_hit"]
    cols = _columns(out)
    assert max(abs(v) for v in cols["tau_cmd_nm"]) == 20.0 and max(abs(v) for v in cols["tau_demand_nm"]) == 200.0


def test_canrig_run_exit_status_for_a_raising_law(tmp_path):
    spec = f"{BAD}:Raises"
    res = subprocess.run(
        [sys.executable, "-m", "canrig.tools.cli.main", "run", "--law", spec, "--duration", "0.3", "--quiet",
         "--out", str(tmp_path / "r")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert res.returncode == 1, res.stderr
    assert f"law {spec} at tick 100: update() raised ZeroDivisionError" in res.stderr


def test_planner_none_gives_the_set_point(tmp_path):
    outcome, _m, out = _run(tmp_path, law=PD, planner="none", duration_s=0.2)
    assert outcome.exit_code == 0
    cols = _columns(out)
    theta_f = 0.6 + 6.7 * math.sin(0.6) / 21.0  # q_d + G sin(q_d) / K
    assert len(set(cols["theta_d_rad"])) == 1 and cols["theta_d_rad"][0] == pytest.approx(theta_f, abs=1e-9)
    assert set(cols["theta_d_dot_rad_s"]) == {0.0}


def test_a_sea_reference_plugin_drives_the_link_reference(tmp_path):
    ref = f"{LAWS / 'references.py'}:LinkSine"
    outcome, m, out = _run(tmp_path, law=PD, reference=ref, duration_s=1.0)
    assert outcome.exit_code == 0 and m["completed"]
    cols = _columns(out)
    t, qd = cols["t_s"], cols["q_target_rad"]

    assert qd[500] == pytest.approx(0.3 * (1 - math.cos(2.0 * t[500])), abs=1e-9)
    # the motor reference is the static equilibrium of the link reference (K = 21, G = 6.7)
    assert cols["theta_d_rad"][500] == pytest.approx(qd[500] + 6.7 * math.sin(qd[500]) / 21.0, abs=1e-9)
    assert m["joints"][0]["target_rad"] is None  # a tracking task


def test_an_arm_plugin_law_with_a_reference_plugin(tmp_path):
    law, ref = f"{LAWS / 'arm_pd.py'}:ArmPD", f"{LAWS / 'references.py'}:ArmSteps"
    outcome, m, out = _run(tmp_path, plant="arm2", law=law, reference=ref, duration_s=1.5)
    assert outcome.exit_code == 0 and m["completed"]
    cols = _columns(out)
    assert cols["q1_ref_rad"][-1] == pytest.approx(0.2) and abs(cols["q1_rad"][-1] - 0.2) < 0.05
    assert "xi1_rad_s" not in cols  # paper B's columns belong to paper B's laws
    assert m["controller"]["torque_bound"]["joints"] == []  # no a-priori bound for this reference


def test_a_plugin_law_sweeps_on_a_paper_plant_with_its_distributions(tmp_path):
    from canrig.tools.sweep import SweepError, run_sweep
    from canrig.tools.sweep.draw import draw

    outcome = run_sweep(
        tmp_path / "sw", plant="sea", laws=(PD, "rise-fir"), runs=2, seed=0, workers=1, duration_s=0.5, plot=False
    )
    rows = outcome.summary["per_law"]
    assert set(rows) == {PD, "rise-fir"} and rows[PD]["completed"] == 2
    csv_rows = list(csv.DictReader(open(tmp_path / "sw" / "runs.csv", encoding="utf-8")))
    by_law = {(r["index"], r["law"]): r for r in csv_rows}
    for i in ("0", "1"):  # the same drawn plant for both laws
        assert by_law[(i, PD)]["stiffness_nm_per_rad"] == by_law[(i, "rise-fir")]["stiffness_nm_per_rad"]
    with pytest.raises(
        SweepError, match=r"--plant pendulum: canrig sweep draws .* paper A's SEA \(sea\) and paper B's arm"
    ):
        run_sweep(tmp_path / "x", plant="pendulum", laws=(PD,), runs=1, seed=0)
    with pytest.raises(ValueError, match=r"plant 'pendulum' has no sweep distributions"):
        draw("pendulum", {}, 0, 0)


def test_a_realtime_run_warns_when_p99_exceeds_a_quarter_period():
    from canrig.tools.cli.run import compute_warning

    m = {"law": PD, "law_compute": {"compute_us": {"p50": 100.0, "p99": 260.0, "max": 400.0}}}
    warning = compute_warning(m, "realtime", 0.001)
    assert warning is not None and "p99 compute time 260.0 us" in warning and "quarter of the 1000 us period" in warning
    assert compute_warning(m, "realtime", 0.002) is None  # 260 us < 500 us
    assert compute_warning(m, "lockstep", 0.001) is None  # time does not count in lockstep


def test_a_plugin_plant_runs_on_the_application_of_its_feedback_kind_without_being_loaded():
    """The controller side of a plug-in plant: run.application picks the application; the plant's
    spec is the rig's alone (the controller never imports it: the file does not even exist)."""
    from canrig.firmware_py.apps.sea import SeaApp
    from canrig.firmware_py.config import build_app, controller_setup_from_doc

    spec = "./no_such_dir/pendulum.py:Pendulum"
    doc = {"run": {"plant": spec, "application": "sea", "law": PD}, "controller": {"sea": {"target_rad": 0.4}}}
    before = set(sys.modules)  # other test modules (test_pendulum_example) are imported at collection
    setup = controller_setup_from_doc(doc)
    assert setup.app_name == "sea" and setup.bringup.plant == "sea" and setup.task.target_rad == 0.4
    app = build_app(setup)
    assert isinstance(app, SeaApp) and app.plant == "sea"
    assert not [m for m in set(sys.modules) - before if "pendulum" in m]
    assert setup.to_doc()["controller"]["sea"]["target_rad"] == 0.4
    with pytest.raises(
        ConfigError, match=r"run\.plant = '\./no_such_dir/pendulum\.py:Pendulum': .*set run\.application"
    ):
        controller_setup_from_doc({"run": {"plant": spec, "law": PD}})
    with pytest.raises(ConfigError, match=r"run.application = 'arm2': applies to a plug-in plant only"):
        resolve(None, {"plant": "sea", "application": "arm2"})


def test_a_plugin_law_on_a_plugin_plant(tmp_path):
    """canrig's example pendulum (motor encoder only) on the SEA's application, found from the
    plant's feedback kind, with a plug-in law from a file: the motor angle reaches the set point."""
    pendulum = Path(__file__).resolve().parent.parent / "examples" / "pendulum.py"
    cfg = tmp_path / "p.toml"
    cfg.write_text(
        f'[run]\nplant = "{pendulum}:Pendulum"\nlaw = "{PD}"\nplanner = "none"\nduration_s = 2.0\n\n'
        "[controller.sea]\nmotor_counts_per_rev = 100000\ngravity_nm = 0.0\ntarget_rad = 0.5\n\n"
        "[controller.law]\nkp = 8.0\nkd = 1.0\ngravity_nm = 2.0\n"
    )
    outcome, m, out = _run(tmp_path, cfg, duration_s=2.0)
    assert outcome.exit_code == 0 and m["completed"]
    assert tomllib.loads((out / "config.toml").read_text())["run"]["application"] == "sea"
    cols = _columns(out)
    assert abs(cols["theta_rad"][-1] - 0.5) < 0.01
    assert cols["q_rad"] == cols["theta_rad"]  # no load encoder: the link is the motor (link_encoder = false)
    bad = tmp_path / "bad.toml"
    bad.write_text('[run]\nplant = "./no_such_plant.py:P"\n')
    with pytest.raises(ConfigError, match=r"bad\.toml:2: run\.plant: plant './no_such_plant\.py:P': no file"):
        resolve(bad)
