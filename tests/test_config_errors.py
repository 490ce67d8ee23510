"""Bad configuration is refused on load: exit 2, one line naming file, line, key, value and the
condition (issue 6, item 5)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from canrig.tools.cli.main import main

CASES = [
    ("unknown key", "[controller.rise]\nl1 = 5.0\ngamma = 1.0\n", 3, "unknown key controller.rise.gamma"),
    ("wrong type", '[controller.rise]\nbeta = "ten"\n', 2, "controller.rise.beta = 'ten': must be a finite number"),
    ("rate not positive", "[run]\nrate_hz = 0.0\n", 2, "run.rate_hz = 0.0: must be in [10, 10000] Hz"),
    (
        "period not positive",
        "[controller.trajectory]\naccel_time_s = 0.0\n",
        2,
        "controller.trajectory.accel_time_s = 0.0: must be > 0",
    ),
    (
        "timeout not positive",
        "[controller]\nresponse_timeout_s = -1.0\n",
        2,
        "controller.response_timeout_s = -1.0: must be > 0",
    ),
    (
        "RISE alpha",
        "[controller.rise]\nalpha = 0.5\n",
        2,
        "controller.rise.alpha = 0.5: must be > 1/2 (eq. 32 of Yin 2018)",
    ),
    ("RISE l1", "[controller.rise]\nl1 = 0.3\n", 2, "controller.rise.l1 = 0.3: must be > 1/2 (eq. 32 of Yin 2018)"),
    (
        "saturated Ke",
        '[run]\nplant = "arm2"\nlaw = "atan"\n\n[controller.atan]\nke = [0.5, 2.0]\n',
        6,
        "controller.atan.ke = [0.5, 2.0]: every value must be >= 1 (eq. 3 of Liu 2009)",
    ),
    (
        "saturated Kxi",
        '[run]\nplant = "arm2"\nlaw = "atan"\n\n[controller.atan]\nkxi = [3.0, 0.9]\n',
        6,
        "controller.atan.kxi = [3.0, 0.9]: every value must be >= 1",
    ),
    ("fault spec", '[run]\nfaults = ["drop=1.5"]\n', 2, "probability 1.5 must be in [0, 1]"),
    (
        "watchdog",
        "[controller.drive]\ncommand_timeout_periods = -1\n",
        2,
        "controller.drive.command_timeout_periods = -1: 0..1000 (0: no RPDO deadline)",
    ),
    ("hold", "[controller]\nhold_ticks = -1\n", 2, "controller.hold_ticks = -1: must be >= 0"),
    (
        "lockstep SYNC loss past its object",
        "[rig]\nlockstep_sync_timeout_s = 61.0\n",
        2,
        "rig.lockstep_sync_timeout_s = 61.0: the drive stores it in object 0x2F11:00 (Lockstep SYNC-loss time)"
        " as 61000 ms, which holds 1..60000 ms",
    ),
    (
        "heartbeat consumer past 16 bits",
        "[run]\nrate_hz = 100.0\n[rig]\nheartbeat_timeout_syncs = 7000\n",
        4,
        "rig.heartbeat_timeout_syncs = 7000: the drive stores it in object 0x1016:01",
    ),
]


def _refused(err: str, out: Path, cfg: Path, line: int, message: str) -> None:
    err = err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err
    assert err.startswith(f"canrig: error: {cfg}:{line}: "), err
    assert message in err, err
    assert not (out / "metrics.json").exists()


@pytest.mark.parametrize("name,text,line,message", CASES, ids=[c[0] for c in CASES])
def test_refused_with_file_line_key_value_condition(tmp_path, capsys, name, text, line, message):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    assert main(["run", "--config", str(cfg), "--out", str(tmp_path / "out")]) == 2
    _refused(capsys.readouterr().err, tmp_path / "out", cfg, line, message)


def test_the_command_itself_refuses_in_one_line(tmp_path):
    """The same through the installed entry point: the process's whole standard error is the line."""
    _, text, line, message = CASES[0]
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    res = subprocess.run(
        [str(Path(sys.executable).with_name("canrig")), "run", "--config", str(cfg), "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 2, res.stderr
    _refused(res.stderr, tmp_path / "out", cfg, line, message)
