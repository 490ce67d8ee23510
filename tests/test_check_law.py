"""``canrig check-law`` (tools/cli/check_law.py) detects for real what makes a law unfit for
replay tests: each law of tests/data/laws/impure.py has one such flaw, and check-law names it
(the law's file and line for a clock read or an unseeded draw); a clean law passes."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from canrig.tools.cli.check_law import check_law

IMPURE = Path(__file__).parent / "data" / "laws" / "impure.py"


@pytest.fixture
def laws(tmp_path):
    """A fresh copy of the file per test: it is loaded (and its names bound) under the watch."""
    dest = tmp_path / "impure.py"
    shutil.copyfile(IMPURE, dest)
    return dest


def _check(laws: Path, cls: str):
    return check_law(f"{laws}:{cls}", "sea", duration_s=0.4)


def _line(laws: Path, text: str) -> str:
    n = next(i for i, line in enumerate(laws.read_text().splitlines(), 1) if text in line)
    return f"{laws}:{n}"


def test_a_clean_law_passes(laws):
    r = _check(laws, "Clean")
    assert r.ok and r.deterministic and not r.clock and not r.unseeded, r.text()
    assert "check-law: OK" in r.text() and "deterministic     yes" in r.text()


@pytest.mark.parametrize(
    "cls,name,line",
    [
        ("ReadsMonotonic", "time.monotonic", "time.monotonic()"),
        ("ReadsPerfCounter", "time.perf_counter", "= perf_counter()"),
    ],
)
def test_a_clock_read_is_named_with_the_laws_line(laws, cls, name, line):
    r = _check(laws, cls)
    assert not r.ok and name in r.clock, r.text()
    assert r.clock[name][_line(laws, line)] == r.ticks * 3  # every tick of the three runs
    assert r.deterministic  # the trace repeats: only the watch sees it
    assert f"{name} from {_line(laws, line)}" in r.text()


@pytest.mark.parametrize(
    "cls,name,line",
    [
        ("DrawsRandom", "random.random", "random.random()"),
        ("UnseededGenerator", "numpy.random.default_rng()", "default_rng()"),
    ],
)
def test_an_unseeded_draw_is_named(laws, cls, name, line):
    r = _check(laws, cls)
    assert not r.ok and name in r.unseeded, r.text()
    assert _line(laws, line) in r.unseeded[name]
    assert not r.deterministic  # and the traces differ


def test_state_outside_the_instance_breaks_determinism(laws):
    r = _check(laws, "ModuleState")
    assert not r.ok and not r.deterministic and not r.clock and not r.unseeded, r.text()
    assert r.runs[0][1] != r.runs[1][1] and "NO: run 2 (another fresh instance)" in r.text()


def test_a_reset_that_forgets_state_is_found(laws):
    r = _check(laws, "ForgetsReset")
    assert not r.ok and r.runs[0][1] == r.runs[1][1] != r.runs[2][1], r.text()
    assert "NO: run 3 (run 1's instance after reset())" in r.text()


def test_the_papers_laws_pass_and_the_cli_exit_status(laws):
    assert check_law("rise-fir", "sea", duration_s=0.3).ok
    res = subprocess.run(
        [sys.executable, "-m", "canrig.tools.cli.main", "check-law", f"{laws}:DrawsRandom", "--duration", "0.2"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert res.returncode == 1 and "random.random from" in res.stdout and "NOT fit" in res.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "canrig.tools.cli.main", "check-law", "no-such-law"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert bad.returncode == 2 and "no such name" in bad.stderr
