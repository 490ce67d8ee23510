"""The golden traces: each replays identical into today's controller.

Parametrized over the folders in ``tests/data/traces/`` and the registries' (plant, law) pairs, so
a golden trace recorded for a new law is picked up, and a law without one is listed (skipped,
with the command that records it). Recording them is ``python tests/golden.py --write``, never a
side effect of this test.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest
from golden import EXTRAS, GOLDEN_DIR, GOLDEN_DURATION_S, LOGGER_TRACE_NAME, TRACE_NAME, pairs

from canrig.tools.replay import format_report, replay_trace
from canrig.tools.replay.report import EXACT_CHECKS

PRESENT = sorted(p.name for p in GOLDEN_DIR.iterdir() if p.is_dir()) if GOLDEN_DIR.is_dir() else []
NAMES = sorted(set(PRESENT) | {f"{plant}-{law}" for plant, law in pairs()} | set(EXTRAS))


def test_the_golden_folder_is_the_tests_data_folder():
    assert Path(__file__).parent / "data" / "traces" == GOLDEN_DIR


@pytest.mark.parametrize("name", NAMES)
def test_golden_trace_replays_identical(name):
    folder = GOLDEN_DIR / name
    registered = {f"{plant}-{law}" for plant, law in pairs()} | set(EXTRAS)
    if name not in PRESENT:
        hint = name if name in EXTRAS else "/".join(next((p, w) for p, w in pairs() if f"{p}-{w}" == name))
        pytest.skip(f"no golden trace {name}: record one with `python tests/golden.py --write {hint}`")
    assert name in registered, f"{folder}: no such (plant, law) in the registries any more; remove the folder"
    trace = folder / TRACE_NAME
    doc = tomllib.loads((folder / "config.toml").read_text())
    assert name.startswith(f"{doc['run']['plant']}-{doc['run']['law']}")
    assert doc["run"]["duration_s"] == GOLDEN_DURATION_S
    report = replay_trace(trace)
    assert report.identical, format_report(report)
    assert report.notes == [], report.notes  # complete, and its digest is the one recorded
    if name not in EXTRAS:
        assert report.ticks_compared == round(GOLDEN_DURATION_S * doc["run"]["rate_hz"])
        return
    # real time: every recorded tick compared, the skipped ones are the recorded run's
    assert doc["run"]["mode"] == "realtime" and report.ticks_compared == report.ticks_in_trace
    assert report.checks and all(a == b if k in EXACT_CHECKS else b <= a for k, a, b in report.checks), report.checks
    if name.endswith("-realtime"):
        m = json.loads((folder / "metrics.json").read_text())
        assert m["loop"]["skipped_ticks"] > 0 and m["held_ticks"] > 0  # what this golden is for
    else:  # hardware in the loop: the --rig none start-up, and the third node's trace of the same run
        assert doc["run"]["rig"] == "none" and any("boot: reset" in a for a in report.assumed)
        other = replay_trace(folder / LOGGER_TRACE_NAME, folder / "config.toml")
        assert other.identical, format_report(other)
        assert other.frames_compared == report.frames_compared and other.ticks_compared == report.ticks_compared
