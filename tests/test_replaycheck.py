"""``python -m canrig.tools.bench.replaycheck``: a HIL run recorded by can.logger, replayed with
the run's configuration and with a 1 % gain change (docs/replay.md)."""

from __future__ import annotations

import re
import subprocess
import sys

#: a short run at a rate any machine keeps
ARGS = ["--runs", "1", "--rate", "250", "--duration", "0.5"]


def test_one_run_replays_unchanged_and_diverges_changed(tmp_path):
    res = subprocess.run(
        [sys.executable, "-m", "canrig.tools.bench.replaycheck", *ARGS, "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    line = re.search(r"^run  1: .*$", res.stdout, re.M)
    assert line, res.stdout + res.stderr
    assert re.search(r"unchanged (IDENTICAL|AMBIGUOUS at tick \d+), beta x1.01 DIVERGED at tick \d+$", line[0]), line[0]
    assert res.returncode == 0 and "DIVERGED 0 times, changed controller not DIVERGED 0 times" in res.stdout
    assert (tmp_path / "run-01" / "can-logger.log").stat().st_size > 0


def test_bad_counts_are_refused():
    for flag, value, want in (("--runs", "0", "at least 1"), ("--hogs", "-1", "0 or more")):
        res = subprocess.run(
            [sys.executable, "-m", "canrig.tools.bench.replaycheck", flag, value], capture_output=True, text=True
        )
        assert res.returncode == 2 and f"{flag} {value}: must be {want}" in res.stderr
