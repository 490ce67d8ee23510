"""The ``canrig`` command line: exit codes, one-line errors, config.toml reproduces a run."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from canrig.tools.cli.main import main


def canrig(*args, timeout=120):
    return subprocess.run(
        [sys.executable, "-m", "canrig.tools.cli.main", *args], capture_output=True, text=True, timeout=timeout
    )


def test_help_lists_subcommands():
    res = canrig("--help")
    assert res.returncode == 0
    assert "run" in res.stdout and "demo" in res.stdout


def test_run_help_explains_exit_codes():
    res = canrig("run", "--help")
    assert res.returncode == 0
    assert "Exit status" in res.stdout and "--duration" in res.stdout


def test_bad_argument_exits_2():
    res = canrig("run", "--duration", "-1")
    assert res.returncode == 2
    assert "must be a number > 0" in res.stderr


def test_unknown_law_exits_2():
    res = canrig("run", "--law", "pid")
    assert res.returncode == 2
    line = res.stderr.strip()
    assert "\n" not in line and "Traceback" not in line
    assert (
        "run.law: law 'pid': no such name in entry-point group canrig.laws" in line
        and "rise-fir" in line
        and "FILE.py:CLASS" in line
    )


def test_config_error_names_file_line_key_and_condition(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[run]\nduration_s = 1.0\n\n[controller.rise]\nl1 = 5.0\nalpha = 0.3\n")
    res = canrig("run", "--config", str(cfg), "--out", str(tmp_path / "out"))
    assert res.returncode == 2
    line = res.stderr.strip()
    assert "\n" not in line and "Traceback" not in line
    assert f"{cfg}:6:" in line and "controller.rise.alpha = 0.3" in line and "> 1/2" in line


def test_unknown_key_is_refused_with_its_line(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[rig]\nsubsteps = 10\nsub_steps = 4\n")
    res = canrig("run", "--config", str(cfg))
    assert res.returncode == 2
    assert f"{cfg}:3:" in res.stderr and "unknown key rig.sub_steps" in res.stderr and "substeps" in res.stderr


def test_wrong_type_is_refused(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text('[rig.sea]\nstiffness_nm_per_rad = "stiff"\n')
    res = canrig("run", "--config", str(cfg))
    assert res.returncode == 2
    assert f"{cfg}:2:" in res.stderr and "must be a finite number" in res.stderr


def test_invalid_toml_names_the_line(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[run]\nduration_s = = 1\n")
    res = canrig("run", "--config", str(cfg))
    assert res.returncode == 2 and f"{cfg}:2:" in res.stderr and "not valid TOML" in res.stderr


def test_missing_config_file(tmp_path):
    res = canrig("run", "--config", str(tmp_path / "nope.toml"))
    assert res.returncode == 2 and "file not found" in res.stderr


def test_config_toml_reproduces_the_run_and_flags_override(tmp_path):
    first = tmp_path / "first"
    assert main(["run", "--no-plot", "--duration", "0.6", "--seed", "3", "--out", str(first), "--quiet"]) == 0
    m1 = json.loads((first / "metrics.json").read_text())
    again = tmp_path / "again"
    assert main(["run", "--no-plot", "--config", str(first / "config.toml"), "--out", str(again), "--quiet"]) == 0
    m2 = json.loads((again / "metrics.json").read_text())
    assert m2["trace_digest"] == m1["trace_digest"] and m2["seed"] == 3
    assert (again / "config.toml").read_text() == (first / "config.toml").read_text()
    short = tmp_path / "short"
    assert (
        main(
            [
                "run",
                "--no-plot",
                "--config",
                str(first / "config.toml"),
                "--duration",
                "0.2",
                "--out",
                str(short),
                "--quiet",
            ]
        )
        == 0
    )
    m3 = json.loads((short / "metrics.json").read_text())
    assert m3["ticks"] == 200 and m3["duration_s"] == 0.2


def test_run_prints_the_table(tmp_path, capsys):
    assert main(["run", "--no-plot", "--duration", "0.3", "--out", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    assert "settle s" in out and "link" in out and f"run folder: {tmp_path / 'r'}" in out


@pytest.mark.parametrize("section", ["[bogus]\nx = 1\n", "[controller.pid]\nkp = 1.0\n"])
def test_unknown_tables_refused(tmp_path, section):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(section)
    res = canrig("run", "--config", str(cfg))
    assert res.returncode == 2 and "unknown table" in res.stderr
