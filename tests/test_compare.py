"""``canrig compare``: every law on the same rig, through canrig run's own session.

Short lockstep runs (1 s, the SEA). What is checked: the numbers in compare.json and compare.md are
each run folder's metrics.json (nothing recomputed differently), a law's run is the run ``canrig
run`` makes (same trace digest), the limit count is the samples', a faulted run exits 1, bad
arguments exit 2 before anything runs, ``--runs`` adds the sweep's distributions, and Ctrl-C keeps
what finished.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from canrig.tools.cli.main import main


def _cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def two_laws(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("cmp")
    code, stdout, stderr = _cli(
        "compare", "--plant", "sea", "--law", "rise-fir", "--law", "sgc", "--duration", "1", "--out", str(out)
    )
    assert code == 0, stdout + stderr
    assert "compare: 1/2 rise-fir" in stderr and "compare: 2/2 sgc" in stderr  # progress on stderr
    return out


def test_outputs_hold_each_run_folders_metrics(two_laws):
    doc = json.loads((two_laws / "compare.json").read_text())
    assert [r["law"] for r in doc["laws"]] == ["rise-fir", "sgc"]
    assert doc["mode"] == "lockstep" and doc["duration_s"] == 1.0 and doc["montecarlo"] is None
    for entry in doc["laws"]:
        metrics = json.loads((two_laws / entry["run_folder"] / "metrics.json").read_text())
        assert entry["trace_digest"] == metrics["trace_digest"]
        assert entry["exit_code"] == 0 and entry["ticks"] == 1000
        assert entry["compute_us"] == metrics["law_compute"]["compute_us"] and entry["compute_us"]["p99"] > 0
        (joint,) = entry["joints"]
        for key, value in metrics["joints"][0].items():
            assert joint[key] == value, key
    md = (two_laws / "compare.md").read_text()
    assert "| metric" in md and "`rise-fir`" in md and "`sgc`" in md
    rise, sgc = (e["joints"][0] for e in doc["laws"])
    (row,) = [line for line in md.splitlines() if line.startswith("| overshoot (deg)")]
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1:] == [f"{math.degrees(rise['overshoot_rad']):.3f}", f"{math.degrees(sgc['overshoot_rad']):.3f}"]
    assert (two_laws / "compare.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and "](compare.png)" in md


def test_the_arm_gets_a_row_per_joint(tmp_path):
    law = f"{Path(__file__).resolve().parent.parent / 'examples' / 'arm_computed_torque.py'}:ComputedTorque"
    code, stdout, err = _cli(
        "compare", "--plant", "arm2", "--law", "atan", "--law", law, "--duration", "1", "--out", str(tmp_path)
    )
    assert code == 0, err
    doc = json.loads((tmp_path / "compare.json").read_text())
    assert [[j["name"] for j in r["joints"]] for r in doc["laws"]] == [["joint1", "joint2"]] * 2
    md = (tmp_path / "compare.md").read_text()
    for name in ("joint1", "joint2"):
        assert f"| settling time (s), {name}" in md and f"| peak torque (Nm), {name}" in md
    assert "residual vibration" not in md  # tracking joints have none: the row is left out
    # computed torque asks joint 1 for more than its 120 Nm at the start; atan is bounded
    assert [r["joints"][0]["limit_ticks"] > 0 for r in doc["laws"]] == [False, True]
    assert "ticks beyond the 120 Nm limit, joint1" in stdout


def test_a_laws_run_is_the_run_canrig_run_makes(two_laws, tmp_path):
    code, _out, err = _cli("run", "--law", "sgc", "--duration", "1", "--out", str(tmp_path / "run"), "--quiet")
    assert code == 0, err
    alone = json.loads((tmp_path / "run" / "metrics.json").read_text())
    doc = json.loads((two_laws / "compare.json").read_text())
    assert doc["laws"][1]["trace_digest"] == alone["trace_digest"]


def test_limit_ticks_are_counted_from_the_samples(two_laws):
    doc = json.loads((two_laws / "compare.json").read_text())
    for entry in doc["laws"]:
        (joint,) = entry["joints"]
        with open(two_laws / entry["run_folder"] / "samples.csv", newline="") as fh:
            demand = [abs(float(r["tau_demand_nm"])) for r in csv.DictReader(fh)]
        assert joint["limit_ticks"] == sum(d > joint["torque_limit_nm"] for d in demand)
        assert (joint["limit_ticks"] > 0) == joint["limit_hit"]


def test_a_lower_limit_is_hit_and_counted(tmp_path):
    """With the limit below what sgc asks (10 Nm at the start), the clamped ticks show up."""
    cfg = tmp_path / "low.toml"
    cfg.write_text("[controller.sea]\ntorque_limit_nm = 6.0\n")
    code, stdout, err = _cli(
        "compare", "--law", "sgc", "--law", "rise-fir", "--config", str(cfg), "--duration", "1", "--out", str(tmp_path)
    )
    assert code == 0, err
    sgc, rise = (e["joints"][0] for e in json.loads((tmp_path / "compare.json").read_text())["laws"])
    assert sgc["limit_ticks"] > 0 and sgc["peak_torque_nm"] == pytest.approx(6.0)
    assert rise["limit_ticks"] == 0
    assert "ticks beyond the 6 Nm limit" in stdout


def test_a_faulted_run_exits_1_and_is_named(tmp_path):
    cfg = tmp_path / "stuck.toml"
    cfg.write_text('[run]\nfaults = ["stuck=0.3:0.3"]\n')
    code, _stdout, err = _cli(
        "compare", "--law", "rise-fir", "--config", str(cfg), "--duration", "1", "--out", str(tmp_path)
    )
    assert code == 1
    doc = json.loads((tmp_path / "compare.json").read_text())
    (entry,) = doc["laws"]
    assert entry["exit_code"] == 1 and entry["faults"]
    assert "rise-fir" in err and "faulted" in err
    assert f"`rise-fir` {entry['faults'][0]['reason']} at tick" in (tmp_path / "compare.md").read_text()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--law", "rise-fir", "--law", "rise-fir"], "--law rise-fir is given twice"),
        (["--law", "rise-fir", "--law", "atan"], "run.law = 'atan'"),
        (["--plant", "nope", "--law", "rise-fir"], "plant 'nope'"),
    ],
)
def test_bad_arguments_exit_2_before_anything_runs(tmp_path, argv, message):
    code, _out, err = _cli("compare", *argv, "--duration", "1", "--out", str(tmp_path / "out"))
    assert code == 2
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_runs_adds_the_sweeps_distributions(tmp_path):
    code, _stdout, err = _cli(
        "compare",
        "--law",
        "rise-fir",
        "--law",
        "rise-zvdd",
        "--duration",
        "2",
        "--runs",
        "3",
        "--seed",
        "4",
        "--workers",
        "1",
        "--out",
        str(tmp_path),
        "--no-plot",
    )
    assert code == 0, err
    doc = json.loads((tmp_path / "compare.json").read_text())
    sweep = json.loads((tmp_path / "sweep" / "sweep.json").read_text())
    assert doc["montecarlo"]["per_law"] == sweep["per_law"] and doc["montecarlo"]["seed"] == 4
    assert sweep["runs_done"] == 3 and sweep["laws"] == ["rise-fir", "rise-zvdd"]
    stats = sweep["per_law"]["rise-zvdd"]["residual_deg"]
    (row,) = [line for line in (tmp_path / "compare.md").read_text().splitlines() if "residual, deg pp" in line]
    assert f"{stats['p5']:.3f} / {stats['p50']:.3f} / {stats['p95']:.3f}" in row
    assert not (tmp_path / "compare.png").exists() and "compare.png" not in (tmp_path / "compare.md").read_text()
    runs = sorted((tmp_path / "runs").iterdir())
    assert len(runs) == 2 and all((r / "metrics.json").exists() and not (r / "plot.png").exists() for r in runs)


def test_ctrl_c_keeps_what_finished(tmp_path):
    """SIGINT while the second law runs: the first law's row stays as it finished, the second is
    the interrupted run's (its run folder written), nothing after it runs, exit 130."""
    canrig = Path(sys.executable).with_name("canrig")
    laws = ["--law", "rise-fir", "--law", "sgc", "--law", "rise-zvdd"]
    proc = subprocess.Popen(
        [str(canrig), "compare", *laws, "--duration", "8", "--out", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 240
        # compare.json appears when the first run has finished; then the second one is going
        while not (tmp_path / "runs" / "2-sgc" / "config.toml").exists():
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.1)
        time.sleep(0.5)
        os.kill(proc.pid, signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, stdout + stderr
    doc = json.loads((tmp_path / "compare.json").read_text())
    assert doc["interrupted"] is True
    first, second = doc["laws"]
    assert first["law"] == "rise-fir" and first["exit_code"] == 0 and first["ticks"] == 8000
    assert second["law"] == "sgc" and second["exit_code"] == 130 and second["ticks"] < 8000
    assert (tmp_path / "runs" / "2-sgc" / "metrics.json").exists()
    assert not (tmp_path / "runs" / "3-rise-zvdd").exists()
    assert "**Interrupted**" in (tmp_path / "compare.md").read_text()
    assert "interrupted after 2 of 3 laws" in stderr


RAISING_LAW = '''

class Breaks:
    """Holds the motor at zero torque, then raises at tick 300."""

    Params = None

    def __init__(self, params, period_s):
        self.period_s = period_s
        self.reset()

    def reset(self):
        self.k = 0

    def update(self, x):
        self.k += 1
        if self.k > 300:
            raise RuntimeError("gain table exhausted")
        return 0.0
'''


def test_a_plug_in_law_that_raises_faults_alone(tmp_path):
    """Two laws, one of them a file that raises: its run is a safe stop naming the law, the other
    completes, the comparison exits 1 and says which."""
    law = tmp_path / "breaks.py"
    law.write_text(RAISING_LAW)
    code, stdout, err = _cli(
        "compare", "--law", "rise-fir", "--law", f"{law}:Breaks", "--duration", "1", "--out", str(tmp_path / "out")
    )
    assert code == 1, stdout + err
    good, bad = json.loads((tmp_path / "out" / "compare.json").read_text())["laws"]
    assert good["exit_code"] == 0 and good["ticks"] == 1000
    assert bad["exit_code"] == 1 and bad["ticks"] < 1000
    (fault,) = bad["faults"]
    assert "gain table exhausted" in fault["detail"] and "Breaks" in fault["detail"]
    assert f"{law}:Breaks: faulted" in err
    assert "| run " in (tmp_path / "out" / "compare.md").read_text()
