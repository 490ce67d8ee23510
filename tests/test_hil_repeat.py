"""``python -m canrig.tools.bench.hil --repeat N``: one controller run after another against one
standalone rig that stays on, as a user runs them against a drive.

Whether each run completes is the machine's timing (the benchmark's figures, not asserted here);
what is asserted is what does not depend on it: every run reports, and no later run is faulted by
what the earlier one left in the drive (its last heartbeat, its SYNC counter).
"""

from __future__ import annotations

import re
import subprocess
import sys

#: a short run at a rate any machine keeps
ARGS = ["--repeat", "3", "--rates", "250", "--profiles", "canrig", "--duration", "0.5"]


def test_repeat_runs_one_after_another_against_one_rig(tmp_path):
    res = subprocess.run(
        [sys.executable, "-m", "canrig.tools.bench.hil", *ARGS, "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr
    runs = re.findall(r"^\s+250 Hz canrig\s+run\s+(\d): (\S+)", res.stdout, re.M)
    assert [n for n, _ in runs] == ["1", "2", "3"], res.stdout
    for _, ended in runs:  # a run may fault on a host stall, never on the drive's memory of the last one
        assert ended in ("completed;", "controller_stalled", "feedback_lost"), res.stdout
    assert "heartbeat" not in res.stdout and "command_timeout" not in res.stdout, res.stdout
    assert re.search(r"^\s+250 Hz canrig\s+\d of 3 runs completed$", res.stdout, re.M), res.stdout
    for n in (1, 2, 3):
        assert (tmp_path / "repeat-canrig-250" / f"run-0{n}" / "metrics.json").is_file()


def test_repeat_refuses_a_negative_count():
    res = subprocess.run(
        [sys.executable, "-m", "canrig.tools.bench.hil", "--repeat", "-1"], capture_output=True, text=True
    )
    assert res.returncode == 2 and "--repeat -1: must be 0 (off) or a number of runs" in res.stderr
