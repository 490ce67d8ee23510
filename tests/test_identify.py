"""``canrig identify`` on the virtual rig, from traces of canrig and of python-can's logger.

The acceptance: on the nominal rig and on shifted rigs (link inertia scaled as in the report's
sweep) the identified link frequency is within 2 % of the rig's true one and the damping ratio
within 20 %. The true values are computed here, independently of the identification: the
motor-held natural frequency ``sqrt((K + G cos q0) / M)`` and ``C / (2 M omega)`` of the rig's
configured parameters, at ``q0`` = the mean of the controller's own link samples (samples.csv)
over the window identify.json reports. Three shifted rigs run here (-30 %, +30 %, +50 %), the
nominal rig in the hardware-path test (a standalone rig, --rig none) and from a rise-fir run's
trace; every shift runs in ``canrig report``.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import can
import pytest
from helpers import sigint_default
from remote_bus import remote_server, stop

from canrig.tools.cli.main import main
from canrig.tools.report.plan import inertia_for_shift

SHIFTS = (-0.30, 0.30, 0.50)


def _true_mode(run_dir: Path, t0: float, t1: float) -> tuple[float, float]:
    rig = tomllib.loads((run_dir / "config.toml").read_text())["rig"]["sea"]
    with open(run_dir / "samples.csv", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    q = [float(r["q_rad"]) for r in rows if t0 - 1e-9 <= float(r["t_s"]) <= t1 + 1e-9]
    q0 = sum(q) / len(q)
    k, g, m, c = (
        rig["stiffness_nm_per_rad"],
        rig["gravity_nm"],
        rig["link_inertia_kg_m2"],
        rig["link_damping_nm_s_per_rad"],
    )
    omega = math.sqrt((k + g * math.cos(q0)) / m)
    return omega, c / (2.0 * m * omega)


def _rig_config(path: Path, shift: float) -> Path:
    path.write_text(f"[rig.sea]\nlink_inertia_kg_m2 = {inertia_for_shift(shift)!r}\n", encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def identified(tmp_path_factory) -> dict[float, Path]:
    """``canrig identify --config RIG.toml --out DIR`` for each shift (lockstep, virtual rig)."""
    out = {}
    for shift in SHIFTS:
        d = tmp_path_factory.mktemp(f"identify{round(100 * shift):+d}")
        cfg = _rig_config(d / "rig.toml", shift)
        assert main(["identify", "--plant", "sea", "--config", str(cfg), "--out", str(d / "out"), "--quiet"]) == 0
        out[shift] = d / "out"
    return out


@pytest.mark.parametrize("shift", SHIFTS)
def test_identified_mode_is_the_rigs_true_one(identified, shift):
    out = identified[shift]
    res = json.loads((out / "identify.json").read_text())
    true_w, true_z = _true_mode(out / "run", res["window"]["start_s"], res["window"]["end_s"])
    assert true_w == pytest.approx(11.52 * (1 + shift), rel=0.01)  # the shift did move the rig
    w, z = res["link_frequency_rad_s"], res["damping_ratio"]
    assert w["value"] == pytest.approx(true_w, rel=0.02)
    assert z["value"] == pytest.approx(true_z, rel=0.20)
    assert w["ci95"][0] < w["value"] < w["ci95"][1] and z["ci95"][0] < z["value"] < z["ci95"][1]
    # measured here: within 0.1 % and 1 %; K and M within 1 % of the rig's
    assert w["value"] == pytest.approx(true_w, rel=1e-3) and z["value"] == pytest.approx(true_z, rel=0.01)
    rig = tomllib.loads((out / "run" / "config.toml").read_text())["rig"]["sea"]
    assert res["physical"]["determined"] is True
    assert res["stiffness_nm_per_rad"]["value"] == pytest.approx(rig["stiffness_nm_per_rad"], rel=0.01)
    assert res["link_inertia_kg_m2"]["value"] == pytest.approx(rig["link_inertia_kg_m2"], rel=0.01)
    assert res["tuning"]["zvdd"]["omega_rad_s"] == pytest.approx(w["value"], rel=1e-4)
    assert (out / "identify.png").stat().st_size > 20_000


def test_the_experiment_is_an_ordinary_run_within_the_limiter(identified):
    m = json.loads((identified[0.30] / "run" / "metrics.json").read_text())
    assert m["law"] == "identify" and m["completed"] and not m["faults"]
    assert m["trace"]["reconciliation"]["ok"]
    j = m["joints"][0]
    assert j["peak_torque_nm"] <= j["torque_limit_nm"] and not j["limit_hit"]


def test_identified_toml_runs_both_planners(identified, tmp_path):
    out = identified[0.30]
    cfg = out / "identified.toml"
    res = json.loads((out / "identify.json").read_text())
    for law in ("rise-zvdd", "rise-fir"):
        argv = ["run", "--config", str(cfg), "--law", law, "--duration", "1"]
        assert main([*argv, "--out", str(tmp_path / law), "--quiet"]) == 0
        used = tomllib.loads((tmp_path / law / "config.toml").read_text())
        assert used["rig"]["sea"]["link_inertia_kg_m2"] == pytest.approx(inertia_for_shift(0.30))
        if law == "rise-zvdd":
            assert used["controller"]["zvdd"]["omega_rad_s"] == res["tuning"]["zvdd"]["omega_rad_s"]
        else:
            assert used["controller"]["fir"]["omega_c_rad_s"] == res["tuning"]["fir"]["omega_c_rad_s"]


def _residual_after_deg(run_dir: Path, t0: float = 1.6) -> float:
    with open(run_dir / "samples.csv", encoding="utf-8") as fh:
        q = [float(r["q_rad"]) for r in csv.DictReader(fh) if float(r["t_s"]) >= t0]
    return math.degrees(max(q) - min(q))


def test_retuned_zvdd_at_plus_30_percent_leaves_under_half_the_residual(identified, tmp_path):
    rig = _rig_config(tmp_path / "rig.toml", 0.30)
    nominal, retuned = tmp_path / "nominal", tmp_path / "retuned"
    short = ["--law", "rise-zvdd", "--duration", "3", "--quiet"]  # residual after 1.6 s, both runs alike
    assert main(["run", "--config", str(rig), *short, "--out", str(nominal)]) == 0
    cfg = identified[0.30] / "identified.toml"
    assert main(["run", "--config", str(cfg), *short, "--out", str(retuned)]) == 0
    before, after = _residual_after_deg(nominal), _residual_after_deg(retuned)
    assert before > 0.3  # the nominal 11.5 rad/s ZVDD on a 15 rad/s link
    assert after < 0.5 * before


def test_identify_a_rise_fir_run_and_a_trace_without_configuration(sea_run, tmp_path, capsys):
    run_dir = sea_run.out_dir
    assert main(["identify", str(run_dir / "trace.log"), "--out", str(tmp_path / "a")]) == 0
    a = json.loads((tmp_path / "a" / "identify.json").read_text())
    true_w, true_z = _true_mode(run_dir, a["window"]["start_s"], a["window"]["end_s"])
    assert a["link_frequency_rad_s"]["value"] == pytest.approx(true_w, rel=0.02)
    assert a["damping_ratio"]["value"] == pytest.approx(true_z, rel=0.20)
    assert "configuration" in a["source"]["rate_source"]
    # the same trace alone: counts per turn by default, the rate from the SYNC time stamps
    bare = tmp_path / "bare" / "trace.log"
    bare.parent.mkdir()
    shutil.copyfile(run_dir / "trace.log", bare)
    assert main(["identify", str(bare), "--out", str(tmp_path / "b")]) == 0
    b = json.loads((tmp_path / "b" / "identify.json").read_text())
    assert b["source"]["rate_source"].startswith("SYNC time stamps") and b["source"]["rate_hz"] == pytest.approx(1000)
    assert b["link_frequency_rad_s"]["value"] == pytest.approx(a["link_frequency_rad_s"]["value"], rel=1e-9)
    # identified.toml of a run configuration keeps the run's law
    assert tomllib.loads((tmp_path / "a" / "identified.toml").read_text())["run"]["law"] == "rise-fir"


def test_identify_a_trace_recorded_by_python_can_logger(tmp_path):
    """python -m can.logger joins a python-can-remote server as a third node while a rise-fir run
    (rig process, lockstep) goes on; canrig identify reads the logger's file."""
    log = tmp_path / "logger.log"
    run_dir = tmp_path / "run"
    with remote_server() as url:
        logger = subprocess.Popen(
            [sys.executable, "-m", "can.logger", "-i", "remote", "-c", url, "-f", str(log)],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            preexec_fn=sigint_default,
        )
        witness = None
        try:
            assert logger.stdout is not None
            for line in logger.stdout:  # "Connected to RemoteBus ...", then "Can Logger (Started on ...)"
                if line.startswith("Can Logger"):
                    break
            witness = can.Bus(interface="remote", channel=url)
            argv = ["run", "--duration", "3", "-i", "remote", "-c", url, "--rig", "process"]
            assert main([*argv, "--out", str(run_dir), "--quiet"]) == 0
            frames = json.loads((run_dir / "metrics.json").read_text())["trace"]["frames"]
            deadline = time.monotonic() + 60
            seen = 0
            while seen < frames and time.monotonic() < deadline:  # everything has gone round the server
                seen += witness.recv(0.5) is not None
            assert seen == frames
            time.sleep(0.5)
        finally:
            if witness is not None:
                witness.shutdown()
            stop(logger)
        assert logger.returncode == 0
    # the logger's file has no configuration beside it, and wall-clock stamps of a lockstep run
    assert main(["identify", str(log), "--config", str(run_dir / "config.toml"), "--out", str(tmp_path / "id")]) == 0
    res = json.loads((tmp_path / "id" / "identify.json").read_text())
    assert res["source"]["frames"] == frames
    true_w, true_z = _true_mode(run_dir, res["window"]["start_s"], res["window"]["end_s"])
    assert res["link_frequency_rad_s"]["value"] == pytest.approx(true_w, rel=0.02)
    assert res["damping_ratio"]["value"] == pytest.approx(true_z, rel=0.20)


def test_identify_reads_blf_and_asc(sea_run, tmp_path):
    cfg = sea_run.out_dir / "config.toml"
    for suffix in (".blf", ".asc"):
        trace = tmp_path / f"trace{suffix}"
        argv = ["run", "--config", str(cfg), "--duration", "3", "--trace", str(trace)]
        assert main([*argv, "--out", str(tmp_path / suffix[1:]), "--quiet"]) == 0
        assert main(["identify", str(trace), "--config", str(cfg), "--out", str(tmp_path / f"id{suffix}")]) == 0
        res = json.loads((tmp_path / f"id{suffix}" / "identify.json").read_text())
        assert res["link_frequency_rad_s"]["value"] == pytest.approx(11.52, rel=0.01)


def test_bad_input_exits_2_with_one_line(tmp_path, data_dir, capsys):
    bad = tmp_path / "bad.log"
    bad.write_text("(0.000000) can0 080#01\n(0.001000) can0 181#00112\n", encoding="utf-8")
    assert main(["identify", str(bad)]) == 2
    assert "bad.log:2" in capsys.readouterr().err
    arm = data_dir / "traces" / "arm2-atan" / "trace.log.gz"
    assert main(["identify", str(arm), "--plant", "sea", "--config", str(tmp_path / "none.toml")]) == 2
    assert main(["identify", str(arm)]) == 2  # its config.toml says arm2
    assert "sea" in capsys.readouterr().err
    assert main(["identify", str(bad), "--rig", "none"]) == 2
    assert main(["identify", str(bad), "--window", "1.6"]) == 2
    assert main(["identify", "--plant", "arm2"]) == 2


def test_a_run_without_a_ring_cannot_identify(tmp_path, capsys):
    assert main(["run", "--law", "sgc", "--duration", "0.2", "--out", str(tmp_path / "r"), "--quiet"]) == 0
    assert main(["identify", str(tmp_path / "r" / "trace.log"), "--out", str(tmp_path / "id")]) == 1
    assert "cannot identify" in capsys.readouterr().err
    assert not (tmp_path / "id" / "identify.json").exists()


def test_the_excitation_goes_through_the_limiter(tmp_path):
    """With a 2 Nm limit the excitation's demand is clamped: the bus never carries more."""
    cfg = tmp_path / "low.toml"
    cfg.write_text("[controller.sea]\ntorque_limit_nm = 2.0\n", encoding="utf-8")
    out = tmp_path / "run"
    assert (
        main(["run", "--config", str(cfg), "--law", "identify", "--duration", "3", "--out", str(out), "--quiet"]) == 0
    )
    j = json.loads((out / "metrics.json").read_text())["joints"][0]
    assert j["limit_hit"] and j["peak_demand_nm"] > 2.0 and j["peak_torque_nm"] <= 2.0
    from canrig.tools.identify.series import decode_sea
    from canrig.tools.trace.reader import read_trace

    s = decode_sea([f.msg for f in read_trace(out / "trace.log")])
    assert s.cmd_torque_nm.size == 3000 and max(abs(s.cmd_torque_nm)) <= 2.0


@pytest.mark.parametrize(
    ("fault", "controller_reason", "rig_reason"),
    [
        ("burst=0.002:4@ENCODERS_1", "feedback_lost", None),
        ("ctrl:burst=0.005:4@TORQUE_COMMAND_1", None, "command_timeout"),
    ],
)
def test_the_experiment_trips_the_same_watchdogs(tmp_path, capsys, fault, controller_reason, rig_reason):
    out = tmp_path / "id"
    assert main(["identify", "--fault", fault, "--seed", "1", "--out", str(out), "--quiet"]) == 1
    assert "identification run faulted" in capsys.readouterr().err
    m = json.loads((out / "run" / "metrics.json").read_text())
    reasons = {f["reason"] for f in m["faults"]}
    if controller_reason:
        assert controller_reason in reasons
    if rig_reason:
        assert rig_reason in {f["reason"] for f in m["rig"]["faults"]}
    assert not (out / "identify.json").exists()


def test_identify_on_the_hardware_path_with_a_standalone_rig(tmp_path):
    """``canrig identify --rig none`` over an external bus, against ``canrig rig`` started on its
    own (what a real drive is to the controller): NMT reset, boot-up, the experiment, the analysis.
    A shorter experiment keeps it quick (1 s approach, holds of 1.5 s)."""
    cfg = tmp_path / "short.toml"
    # lockstep watchdogs run on wall time: generous ones keep a loaded machine from tripping them
    cfg.write_text(
        "[controller]\nresponse_timeout_s = 10.0\n[controller.excitation]\napproach_s = 1.0\nhold_s = 1.5\n"
        "[rig]\nlockstep_sync_timeout_s = 20.0\n",
        encoding="utf-8",
    )
    with remote_server() as url:
        rig_argv = ["rig", "--plant", "sea", "--config", str(cfg), "-i", "remote", "-c", url]
        rig = subprocess.Popen(
            [sys.executable, "-m", "canrig.tools.cli.main", *rig_argv],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            preexec_fn=sigint_default,
        )
        try:
            argv = ["identify", "--plant", "sea", "--rig", "none", "-i", "remote", "-c", url, "--config", str(cfg)]
            assert main([*argv, "--out", str(tmp_path / "id"), "--quiet"]) == 0
        finally:
            stop(rig)
    assert rig.returncode == 0
    res = json.loads((tmp_path / "id" / "identify.json").read_text())
    m = json.loads((tmp_path / "id" / "run" / "metrics.json").read_text())
    assert m["rig_mode"] == "none" and m["bus"] == "external" and m["completed"]
    true_w, true_z = _true_mode(tmp_path / "id" / "run", res["window"]["start_s"], res["window"]["end_s"])
    assert res["link_frequency_rad_s"]["value"] == pytest.approx(true_w, rel=0.02)
    assert res["damping_ratio"]["value"] == pytest.approx(true_z, rel=0.20)
