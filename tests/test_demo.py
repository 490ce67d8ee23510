"""``canrig demo`` on a machine that cannot keep 1 kHz: the real-time run's fault is reported, its
folder kept, and the experiment shown in lockstep; any other ending is returned as it is.

The runs themselves (real time over processes, lockstep) are tested in test_topologies.py and
test_closed_loop.py; here ``run_and_report`` is replaced by one that writes the metrics.json a run
would have written, so that each ending is reached on every machine, stalled or not.
"""

from __future__ import annotations

import json

import pytest

from canrig.tools.cli import demo
from canrig.tools.cli.main import main

STALLED = {
    "faults": [{"reason": "feedback_lost", "tick": 298}],
    "deadline_misses": 74,
    "ticks": 224,
    "loop": {"lateness_us": {"max": 3349.6}},
}


def test_stalled_names_the_misses_the_lateness_and_the_fault(tmp_path):
    m = tmp_path / "metrics.json"
    m.write_text(json.dumps(STALLED))
    assert demo._stalled(m) == "74 deadline misses in 224 ticks, lateness up to 3.3 ms, then feedback_lost"


@pytest.mark.parametrize(
    "metrics",
    [
        {"faults": [], "deadline_misses": 12, "ticks": 5000},  # completed despite misses
        {"faults": [{"reason": "emcy"}], "deadline_misses": 0, "ticks": 150},  # a fault the clock did not cause
        None,  # no metrics.json (the run was refused before it started)
    ],
)
def test_not_stalled(tmp_path, metrics):
    m = tmp_path / "metrics.json"
    if metrics is not None:
        m.write_text(json.dumps(metrics))
    assert demo._stalled(m) is None


class Runs:
    """Stands in for run_and_report: records each run and writes the metrics it is told to."""

    def __init__(self, realtime_metrics: dict, realtime_code: int) -> None:
        self.calls: list[tuple[str, object]] = []
        self.realtime = (realtime_metrics, realtime_code)

    def __call__(self, overrides, config, out, quiet):
        self.calls.append((overrides["mode"], out))
        if overrides["mode"] == "lockstep":
            return 0
        out.mkdir(parents=True)
        (out / "metrics.json").write_text(json.dumps(self.realtime[0]))
        return self.realtime[1]


def test_a_stalled_real_time_run_is_followed_by_the_lockstep_run(tmp_path, monkeypatch, capsys):
    runs = Runs(STALLED, 1)
    monkeypatch.setattr(demo, "run_and_report", runs)
    assert main(["demo", "--out", str(tmp_path / "d")]) == 0
    assert runs.calls == [("realtime", tmp_path / "d"), ("lockstep", tmp_path / "d-lockstep")]
    err = capsys.readouterr().err
    assert "did not keep 1 kHz real time (74 deadline misses" in err and str(tmp_path / "d") in err


def test_realtime_only_returns_the_real_time_status(tmp_path, monkeypatch):
    runs = Runs(STALLED, 1)
    monkeypatch.setattr(demo, "run_and_report", runs)
    assert main(["demo", "--realtime-only", "--out", str(tmp_path / "d")]) == 1
    assert [mode for mode, _ in runs.calls] == ["realtime"]


@pytest.mark.parametrize(
    ("metrics", "code"),
    [
        ({"faults": [], "deadline_misses": 0, "ticks": 5000}, 0),
        ({"faults": [{"reason": "emcy"}], "deadline_misses": 0}, 1),
    ],
)
def test_any_other_ending_is_returned_as_it_is(tmp_path, monkeypatch, metrics, code):
    runs = Runs(metrics, code)
    monkeypatch.setattr(demo, "run_and_report", runs)
    assert main(["demo", "--out", str(tmp_path / "d")]) == code
    assert [mode for mode, _ in runs.calls] == ["realtime"]
