"""The golden traces: each replays identical into today's controller.

Parametrized over the folders in ``tests/data/traces/`` and the registries' (plant, law) pairs, so
a golden trace recorded for a new law is picked up, and a law without one is listed (skipped,
with the command that records it). Recording them is ``python -m tools.golden --write``, never a
side effect of this test.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from tools.golden import GOLDEN_DIR, GOLDEN_DURATION_S, TRACE_NAME, pairs
from tools.replay import format_report, replay_trace

PRESENT = sorted(p.name for p in GOLDEN_DIR.iterdir() if p.is_dir()) if GOLDEN_DIR.is_dir() else []
NAMES = sorted(set(PRESENT) | {f"{plant}-{law}" for plant, law in pairs()})


def test_the_golden_folder_is_the_tests_data_folder():
    assert GOLDEN_DIR == Path(__file__).parent / "data" / "traces"


@pytest.mark.parametrize("name", NAMES)
def test_golden_trace_replays_identical(name):
    folder = GOLDEN_DIR / name
    registered = {f"{plant}-{law}" for plant, law in pairs()}
    if name not in PRESENT:
        plant, law = next((p, w) for p, w in pairs() if f"{p}-{w}" == name)
        pytest.skip(f"no golden trace for {plant}/{law}: record one with `python -m tools.golden --write {plant}/{law}`")
    assert name in registered, f"{folder}: no such (plant, law) in the registries any more; remove the folder"
    trace = folder / TRACE_NAME
    doc = tomllib.loads((folder / "config.toml").read_text())
    assert f"{doc['run']['plant']}-{doc['run']['law']}" == name
    assert doc["run"]["duration_s"] == GOLDEN_DURATION_S
    report = replay_trace(trace)
    assert report.identical, format_report(report)
    assert report.notes == [], report.notes  # complete, and its digest is the one recorded
    assert report.ticks_compared == round(GOLDEN_DURATION_S * doc["run"]["rate_hz"])
