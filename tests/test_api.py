"""``import canrig``: the Python API is the CLI's functions, returning what the CLI writes.

``canrig.run`` gives the run folder's metrics.json and samples.csv as a dict and numpy arrays;
``canrig.replay`` the report ``canrig replay`` prints; ``canrig.sweep`` and ``canrig.compare`` the
outcomes of their commands. ``import canrig`` itself loads none of it.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

import canrig
from canrig.runtime.configfile import ConfigError


def test_import_canrig_is_light():
    code = (
        "import sys, canrig\n"
        "heavy = [m for m in ('numpy', 'matplotlib', 'can', 'canrig.tools.run.session', 'canrig.firmware_py') "
        "if m in sys.modules]\n"
        "print(heavy, sorted(canrig.__all__))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[] ['RunResult', 'compare', 'replay', 'run', 'sweep']"


@pytest.fixture(scope="module")
def short_run(tmp_path_factory) -> canrig.RunResult:
    return canrig.run(law="rise-fir", duration_s=0.5, out=tmp_path_factory.mktemp("api") / "run", plot=False)


def test_run_returns_the_run_folders_metrics_and_samples(short_run):
    r = short_run
    assert r.exit_code == 0 and r.completed
    assert r.metrics == json.loads((r.out_dir / "metrics.json").read_text())
    with open(r.out_dir / "samples.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert list(r.columns) == rows[0]
    table = np.array(rows[1:], dtype=float)
    assert len(table) == 500
    for i, name in enumerate(r.columns):
        assert isinstance(r.samples[name], np.ndarray) and r.samples[name].dtype == np.float64
        # samples.csv holds %.10g of the same values
        np.testing.assert_allclose(r.samples[name], table[:, i], rtol=1e-9, atol=1e-12)
    assert r.samples["t_s"][1] - r.samples["t_s"][0] == pytest.approx(1e-3)


def test_run_is_the_run_the_cli_makes(short_run, tmp_path):
    from canrig.tools.cli.main import main

    assert main(["run", "--no-plot", "--duration", "0.5", "--out", str(tmp_path), "--quiet"]) == 0
    assert json.loads((tmp_path / "metrics.json").read_text())["trace_digest"] == short_run.metrics["trace_digest"]


def test_run_keys_and_errors(tmp_path):
    r = canrig.run(plant="arm2", law="atan", duration_s=0.2, rate_hz=500, out=tmp_path / "arm")
    assert r.metrics["plant"] == "arm2" and r.metrics["rate_hz"] == 500 and len(r.samples["t_s"]) == 100
    assert {"q1_rad", "q2_rad", "tau1_cmd_nm", "tau2_cmd_nm"} <= set(r.columns)
    with pytest.raises(ConfigError, match=r"unknown key run\.speed"):
        canrig.run(speed=3, out=tmp_path / "bad")
    with pytest.raises(ConfigError, match=r"run\.law = 'atan'"):
        canrig.run(plant="sea", law="atan", out=tmp_path / "bad")
    assert not (tmp_path / "bad").exists()


def test_replay_is_identical_and_finds_a_changed_gain(short_run, tmp_path):
    same = canrig.replay(short_run.out_dir / "trace.log")
    assert same.identical and same.exit_code == 0 and same.frames_compared > 0
    text = (short_run.out_dir / "config.toml").read_text()
    assert "\nbeta = " in text
    changed = tmp_path / "changed.toml"
    changed.write_text(_scale_gain(text, "beta", 1.5))
    diverged = canrig.replay(short_run.out_dir / "trace.log", changed)
    assert not diverged.identical and diverged.exit_code == 1 and diverged.divergences


def _scale_gain(text: str, key: str, factor: float) -> str:
    out = []
    for line in text.splitlines():
        scaled = f"{key} = {float(line.split('=')[1]) * factor!r}" if line.startswith(f"{key} = ") else line
        out.append(scaled)
    return "\n".join(out) + "\n"


def test_sweep_and_compare_are_the_commands(tmp_path):
    s = canrig.sweep("sea", ["rise-fir"], runs=2, seed=3, workers=1, duration_s=1.0, out=tmp_path / "sweep", plot=False)
    assert s.summary == json.loads((tmp_path / "sweep" / "sweep.json").read_text())
    assert s.summary["runs_done"] == 2 and [r["index"] for r in s.rows] == [0, 1]
    c = canrig.compare("rise-fir", "sgc", duration_s=0.5, out=tmp_path / "cmp", plot=False)
    assert c.exit_code == 0 and [r.law for r in c.runs] == ["rise-fir", "sgc"]
    assert c.doc == json.loads((tmp_path / "cmp" / "compare.json").read_text())
    assert c.runs[0].metrics["trace_digest"] != c.runs[1].metrics["trace_digest"]
