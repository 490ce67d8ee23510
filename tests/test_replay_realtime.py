"""Replay of real-time runs that missed deadlines: skipped and held ticks, faults, policies.

Each run here is a real real-time run (wall-clock deadlines, a rig process on a python-can-remote
bus); misses are forced by fault injection (the drive delays encoder frames, the controller's bus
drops SYNCs), so every run has held and skipped ticks whatever the load on the machine, and more
where the machine is slow. Every assertion holds wherever those misses fall.
"""

from __future__ import annotations

import itertools
import tomllib

import pytest
from helpers import NO_PLOT, a_run_that_lasted, slack_config
from replay_ref import changed_config, first_changed_command

from canrig.tools.replay import format_report, replay_trace
from canrig.tools.replay.report import EXACT_CHECKS
from canrig.tools.run import session
from canrig.tools.run.config import resolve, write_config
from canrig.tools.trace.reader import read_trace


def _run(tmp_path_factory, name: str, rates, **run):
    """A 2 s real-time run at the first of *rates* that ends without a fault: the forced misses are
    rare and single, so a fault is the host stalling (:func:`helpers.a_run_that_lasted`; at 250 Hz
    and below with the slack of :func:`helpers.slack_config`); each faulted attempt must replay
    identical all the same."""

    def attempt(rate):
        out = tmp_path_factory.mktemp(f"{name}-{rate:g}")
        cfg = slack_config(out, rate)
        return session.run(
            resolve(cfg, {"mode": "realtime", "duration_s": 2.0, "rate_hz": rate, **run}), out / "run", options=NO_PLOT
        )

    return a_run_that_lasted(attempt, rates, lambda o: _replays_identical(o.out_dir / "trace.log"))


def _replays_identical(trace) -> None:
    report = replay_trace(trace)
    assert report.identical, format_report(report)


@pytest.fixture(scope="module")
def misses(tmp_path_factory):
    """1 kHz (lower where the host cannot keep it), 2 s, the drive delaying 2 % of its encoder
    frames past their deadline."""
    return _run(tmp_path_factory, "misses", (1000.0, 500.0, 250.0, 100.0), faults=["delay=0.02:2@ENCODERS_1"])


@pytest.fixture(scope="module")
def faults(tmp_path_factory):
    """The issue's run (500 Hz; lower where the host cannot keep it): the controller's bus drops 1 %
    of the SYNCs, the drive delays 1 % of its encoder frames."""
    return _run(
        tmp_path_factory, "faults", (500.0, 250.0, 100.0), faults=["ctrl:drop=0.01@SYNC", "delay=0.01:2@ENCODERS_1"]
    )


def _identical(outcome) -> None:
    report = replay_trace(outcome.out_dir / "trace.log")
    assert report.identical, format_report(report)
    assert report.notes == [] or all("plans" in n for n in report.notes), report.notes
    m = outcome.metrics
    assert report.frames_compared == report.controller_frames_in_trace == sum(m["frames"]["sent"].values())
    # decided by what the trace holds: equal; late_starts is decided on a time inside a window
    assert report.checks and all(a == b if k in EXACT_CHECKS else b <= a for k, a, b in report.checks), report.checks
    assert [f.reason for f in report.faults] == [f["reason"] for f in m["faults"]]


def _held_by_order(outcome) -> tuple[int, int]:
    """(ticks whose feedback is in the trace before their command, ticks whose is not)."""
    fresh = held = 0
    tick_counter, seen_fb, open_tick = None, False, False
    for f in read_trace(outcome.out_dir / "trace.log"):
        fid = f.msg.arbitration_id
        if fid == 0x080:
            tick_counter, seen_fb, open_tick = f.msg.data[0], False, True
        elif fid == 0x181 and open_tick and f.msg.data[6] == tick_counter:
            seen_fb = True
        elif fid == 0x201 and open_tick:
            fresh += seen_fb
            held += not seen_fb
            open_tick = False
    return fresh, held


@pytest.mark.parametrize("name", ["misses", "faults"])
def test_a_real_time_run_with_missed_deadlines_replays_identical(name, request):
    outcome = request.getfixturevalue(name)
    m = outcome.metrics
    assert m["loop"]["skipped_ticks"] > 0 and m["held_ticks"] > 0, "no forced miss: nothing tested"
    _identical(outcome)


@pytest.mark.parametrize("name", ["misses", "faults"])
def test_the_trace_order_alone_says_which_ticks_held(name, request):
    # a held command goes out before late feedback is taken in: the trace's order is the decision
    outcome = request.getfixturevalue(name)
    fresh, held = _held_by_order(outcome)
    m = outcome.metrics
    assert fresh == m["ticks"] and held == m["missing_feedback"]


@pytest.mark.parametrize("name", ["misses", "faults"])
@pytest.mark.parametrize("key", ["l2", "alpha"])
def test_a_one_percent_gain_change_diverges_in_values_at_the_right_frame(name, key, request, tmp_path):
    outcome = request.getfixturevalue(name)
    trace, cfg = outcome.out_dir / "trace.log", outcome.out_dir / "config.toml"
    changed = changed_config(cfg, tmp_path, "rise", key, 1.01)
    tick, recorded, produced = first_changed_command(trace, cfg, changed)
    report = replay_trace(trace, changed)
    assert report.exit_code == 1 and len(report.divergences) == 1
    d = report.divergences[0]
    assert (d.kind, d.aspect, d.expected_tick) == ("changed", "values", tick), format_report(report)
    assert bytes(d.expected.msg.data) == recorded and bytes(d.produced.data) == produced
    text = format_report(report)
    t = tick / outcome.metrics["rate_hz"]
    assert f"DIVERGED at tick {tick} (t = {t:.3f} s): TORQUE_COMMAND_1 differs in values (target_torque" in text


def _with(outcome, tmp_path, table: str, key: str, value) -> object:
    doc = tomllib.loads((outcome.out_dir / "config.toml").read_text())
    doc["controller"].setdefault(table, {})[key] = value
    write_config(doc, tmp_path / f"{key}.toml")
    return tmp_path / f"{key}.toml"


@pytest.mark.parametrize("policy", ["delay", "fault"])
def test_another_overrun_policy_diverges_in_timing_at_the_first_skip(misses, tmp_path, policy):
    report = replay_trace(misses.out_dir / "trace.log", _with(misses, tmp_path, "realtime", "overrun", policy))
    assert report.exit_code == 1
    d = report.divergences[0]
    assert d.aspect == "timing", format_report(report)
    # the first recorded SYNC counter jump is where the recorded run skipped
    ticks = _ticks(misses)
    before, skipped_to = next((a.k, b.k) for a, b in itertools.pairwise(ticks) if b.k != a.k + 1)
    if policy == "delay":  # the next tick, where the recorded run skipped to a later one
        assert (d.kind, d.expected_tick, d.expected.msg.arbitration_id) == ("changed", skipped_to, 0x080)
        assert d.produced.data[0] == (before + 1) % 240 + 1
    else:  # the safe stop (zero torque first) where the recorded run went on
        assert (d.kind, d.tick, d.produced.arbitration_id) == ("extra", before, 0x201)
        assert bytes(d.produced.data[:2]) == b"\0\0" and [f.reason for f in report.faults] == ["overrun"]
    assert any("overrun policy could not have decided" in n for n in report.notes)


def _ticks(outcome):
    from canrig.tools.replay.view import attribute

    return attribute(read_trace(outcome.out_dir / "trace.log"), realtime=True, period_s=1e-3).ticks


def test_a_run_that_faults_on_overrun_replays_the_same_safe_stop(tmp_path):
    cfg = tmp_path / "fault.toml"
    doc = resolve(
        None, {"mode": "realtime", "rate_hz": 500.0, "duration_s": 2.0, "faults": ["delay=0.05:2@ENCODERS_1"]}
    ).doc
    doc["controller"]["realtime"]["overrun"] = "fault"
    write_config(doc, cfg)
    outcome = session.run(resolve(cfg), tmp_path / "run", options=NO_PLOT)
    assert [f["reason"] for f in outcome.metrics["faults"]] == ["overrun"]
    report = replay_trace(outcome.out_dir / "trace.log")
    assert report.identical, format_report(report)
    assert [(f.reason, f.tick) for f in report.faults] == [(f["reason"], f["tick"]) for f in outcome.metrics["faults"]]


def test_a_start_up_watchdog_fault_with_rig_none_replays(tmp_path):
    # --rig none on a bus where nothing answers: NMT reset-communication, then the boot-up watchdog
    # (1 s instead of the default's 10 s: what is tested is the order of the frames, not the wait)
    cfg = tmp_path / "boot.toml"
    cfg.write_text("[controller]\nbootup_timeout_s = 1.0\n")
    outcome = session.run(
        resolve(
            cfg,
            {
                "mode": "realtime",
                "rig": "none",
                "bus": "external",
                "interface": "virtual",
                "channel": f"nobody-{tmp_path.name}",
                "duration_s": 1.0,
            },
        ),
        tmp_path / "run",
        options=NO_PLOT,
    )
    assert [f["reason"] for f in outcome.metrics["faults"]] == ["watchdog"]
    report = replay_trace(outcome.out_dir / "trace.log")
    assert report.identical, format_report(report)
    # the broadcast reset communication, then the bring-up's retries: a reset of the silent node 1
    # after each boot-up wait ([controller.drive] sdo_attempts = 3 attempts in all)
    assert [f.reason for f in report.faults] == ["watchdog"] and report.frames_compared == 3
    assert any("boot: reset" in a for a in report.assumed)
