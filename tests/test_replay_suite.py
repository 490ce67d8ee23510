"""``canrig replay --all DIR``: a folder of traces (each with its configuration), one line per trace.

The folder is what a bench's regression suite holds: the golden traces (lockstep, real time with
missed deadlines, hardware in the loop with a can.logger trace of the same run, each folder with
its config.toml) and a trace with its configuration beside it as STEM.toml.
"""

from __future__ import annotations

import contextlib
import io
import json
import shutil

import pytest
from golden import GOLDEN_DIR
from replay_ref import changed_config

from canrig.tools.cli.main import main
from canrig.tools.replay.suite import find_traces

GOLDENS = ("sea-rise-fir", "sea-rise-fir-realtime", "sea-rise-fir-hil")


def canrig(*args: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return code, out.getvalue(), err.getvalue()


@pytest.fixture
def suite(tmp_path):
    root = tmp_path / "suite"
    for name in GOLDENS:
        if not (GOLDEN_DIR / name).is_dir():
            pytest.skip(f"no golden trace {name}")
        shutil.copytree(GOLDEN_DIR / name, root / name)
    # a bench trace with its configuration as STEM.toml, and a run folder's logs that are not traces
    shutil.copyfile(GOLDEN_DIR / "sea-rise-fir-hil" / "can-logger.log.gz", root / "bench-1.log.gz")
    shutil.copyfile(GOLDEN_DIR / "sea-rise-fir-hil" / "config.toml", root / "bench-1.toml")
    (root / "sea-rise-fir" / "rig.log").write_text("rig process log, not a trace\n")
    return root


def test_every_trace_is_found_with_its_configuration(suite):
    names = [p.relative_to(suite).as_posix() for p in find_traces(suite)]
    assert names == [
        "bench-1.log.gz",
        "sea-rise-fir/trace.log.gz",
        "sea-rise-fir-hil/can-logger.log.gz",
        "sea-rise-fir-hil/trace.log.gz",
        "sea-rise-fir-realtime/trace.log.gz",
    ]


def test_a_suite_of_identical_traces_exits_0_with_one_line_each(suite):
    code, out, _ = canrig("replay", "--all", str(suite))
    lines = out.splitlines()
    assert code == 0, out
    assert len(lines) == 6 and lines[-1] == "5 of 5 traces identical"
    assert all(": IDENTICAL: " in line for line in lines[:-1])
    assert lines[0].startswith("bench-1.log.gz: IDENTICAL")


def test_one_diverging_trace_fails_the_suite(suite):
    changed = changed_config(suite / "bench-1.toml", suite.parent / "changed", "rise", "l1", 1.01)
    shutil.move(changed, suite / "bench-1.toml")
    code, out, _ = canrig("replay", "--all", str(suite))
    lines = out.splitlines()
    assert code == 1 and lines[-1] == "4 of 5 traces identical"
    assert lines[0].startswith("bench-1.log.gz: DIVERGED at tick ") and "differs in values" in lines[0]


def test_an_unreadable_trace_is_a_line_and_exit_2(suite):
    (suite / "broken.log").write_text("(0.1) can0 080#01\n(0.2) can0 181#0102030\n")
    shutil.copyfile(suite / "bench-1.toml", suite / "broken.toml")
    code, out, _ = canrig("replay", "--all", str(suite))
    assert code == 2
    assert any(line.startswith("broken.log: error: ") and "broken.log:2:" in line for line in out.splitlines())


def test_json_is_one_document_per_trace(suite):
    code, out, err = canrig("replay", "--all", str(suite), "--json")
    docs = json.loads(out)
    assert code == 0 and len(docs) == 5 and {d["result"] for d in docs} == {"identical"}
    assert err.strip() == "5 of 5 traces identical"


def test_the_flags_do_not_clash(suite):
    assert canrig("replay", "--all", str(suite), str(suite / "bench-1.log.gz"))[0] == 2
    code, _, err = canrig("replay", "--all", str(suite), "--all-divergences")
    assert code == 2 and "--all-divergences" in err
    code, _, err = canrig("replay")
    assert code == 2 and "--all DIR" in err
    code, _, err = canrig("replay", "--all", str(suite / "nothing-here"))
    assert code == 2 and "not a folder" in err
