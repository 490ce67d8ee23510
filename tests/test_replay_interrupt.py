"""Ctrl-C at any point replays: the recorded run is interrupted where it was, and its shut-down compared.

A run takes Ctrl-C at its next safe point (:class:`canrig.tools.run.interrupts.InterruptGuard`): in every
wait of the start-up and of a tick, and between ticks. The scan below delivers the interrupt at the
N-th safe point of a run (as if SIGINT had arrived just before it), for N from the very first wait of
the start-up into the ticks, in both modes; one more test sends a real SIGINT to a real-time run in
its own process.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import pytest
from helpers import NO_PLOT, sigint_default, slack_config
from replay_ref import changed_config, first_changed_command

from canrig.tools.replay import format_report, replay_trace
from canrig.tools.run import session
from canrig.tools.run.config import resolve
from canrig.tools.run.interrupts import InterruptGuard
from canrig.tools.trace.reader import read_trace

POINTS = (1, 2, 3, 5, 8, 13, 40, 150, 400)


def _interrupt_at(monkeypatch, n: int) -> None:
    original = InterruptGuard.checkpoint
    calls = [0]

    def checkpoint(self: InterruptGuard) -> None:
        calls[0] += 1
        if calls[0] == n:
            self.received += 1
            self._pending = True  # a SIGINT arrived just before this safe point
        original(self)

    monkeypatch.setattr(InterruptGuard, "checkpoint", checkpoint)


def _syncs(path) -> int:
    return sum(1 for f in read_trace(path, allow_empty=True) if f.msg.arbitration_id == 0x080)


@pytest.mark.parametrize("mode", ["realtime", "lockstep"])
def test_an_interrupt_at_every_kind_of_safe_point_replays_identical(monkeypatch, tmp_path, mode):
    # 100 Hz: a busy machine may still make a real-time run fault before its N-th safe point (its
    # rig thread stalls); that run must replay identical too, it just was not interrupted
    run = {"mode": mode, "rig": "inproc", "bus": "virtual", "rate_hz": 100.0, "duration_s": 3.0}
    landed = []
    for n in POINTS:
        _interrupt_at(monkeypatch, n)
        outcome = session.run(resolve(None, run), tmp_path / f"n{n}", options=NO_PLOT)
        m = outcome.metrics
        assert (outcome.exit_code, m["interrupted"]) == (130, True) or (outcome.exit_code == 1 and m["faults"]), n
        trace = outcome.out_dir / "trace.log"
        report = replay_trace(trace)
        assert report.identical and report.exit_code == 0, (n, format_report(report))
        assert report.frames_compared == sum(m["frames"]["sent"].values())
        if m["interrupted"]:
            landed.append(_syncs(trace))
    # the scan covered the start-up (no SYNC yet) and the ticks
    assert landed and landed[0] == 0 and any(0 < s < 300 for s in landed), landed


def _until_interrupted(attempt, rates=(500.0, 250.0, 100.0, 50.0)):
    """``attempt(rate)`` at each rate in turn until the run was interrupted; returns its result.

    A real-time run on a shared host can fault (the rig's SYNC watchdog, lost feedback) before the
    interrupt reaches it. Such a run is no test of Ctrl-C, so the next rate is tried, but it must still
    have ended in a safe stop that replays identical; a run that ended any other way fails the test.
    *attempt* returns ``(interrupted, metrics, trace)``.
    """
    attempts = []
    for rate in rates:
        interrupted, m, trace = attempt(rate)
        if interrupted:
            return m, trace
        assert m["faults"], (rate, m)
        report = replay_trace(trace)
        assert report.identical, (rate, format_report(report))
        attempts.append(f"{rate:g} Hz: faulted before the interrupt ({m['faults'][0]})")
    raise AssertionError("no run was interrupted: " + "; ".join(attempts))


def test_an_interrupted_trace_diverges_at_the_right_frame_with_a_gain_change(monkeypatch, tmp_path):
    def attempt(rate):
        monkeypatch.undo()
        _interrupt_at(monkeypatch, 300)  # counted afresh in each attempt
        # long enough at every rate for the 300th safe point to come before the end
        run = {
            "mode": "realtime",
            "rate_hz": rate,
            "duration_s": max(2.0, 600 / rate),
            "faults": ["delay=0.02:2@ENCODERS_1"],
        }
        outcome = session.run(resolve(slack_config(tmp_path, rate), run), tmp_path / f"run-{rate:g}", options=NO_PLOT)
        return outcome.metrics["interrupted"], outcome.metrics, outcome.out_dir / "trace.log"

    m, trace = _until_interrupted(attempt)
    assert 20 < m["ticks"] < 1000, m["ticks"]
    cfg = trace.parent / "config.toml"
    assert replay_trace(trace).identical
    changed = changed_config(cfg, tmp_path, "rise", "l2", 1.01)
    tick, recorded, produced = first_changed_command(trace, cfg, changed)
    d = replay_trace(trace, changed).divergences[0]
    assert (d.kind, d.aspect, d.expected_tick) == ("changed", "values", tick)
    assert bytes(d.expected.msg.data) == recorded and bytes(d.produced.data) == produced


def test_a_real_sigint_to_a_real_time_run_replays_identical(tmp_path):
    _until_interrupted(lambda rate: _sigint_run(tmp_path / f"run-{rate:g}", rate))


def _sigint_run(out, rate: float):
    cfg = slack_config(out.parent, rate)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "canrig.tools.cli.main",
            "run",
            "--no-plot",
            *(["--config", str(cfg)] if cfg else []),
            "--mode",
            "realtime",
            "--rate",
            f"{rate:g}",
            "--duration",
            "30",
            "--out",
            str(out),
            "--quiet",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        preexec_fn=sigint_default,
    )
    try:
        deadline = time.monotonic() + 120
        trace = out / "trace.log"
        while (not trace.exists() or trace.stat().st_size < 20_000) and time.monotonic() < deadline:
            if proc.poll() is not None:
                break  # it ended before the signal: a fault (checked by the caller)
            time.sleep(0.05)
        else:
            proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    m = json.loads((out / "metrics.json").read_text())
    if not m["interrupted"]:
        # it faulted first (exit 1), or the SIGINT, sent as it faulted, came during its shut-down (130)
        assert code in (1, 130) and m["faults"], (code, m)
        return False, m, out / "trace.log"
    assert code == 130, (code, m)
    assert m["interrupted"] and 0 < m["ticks"] < 15_000
    report = replay_trace(out / "trace.log")
    assert report.identical, format_report(report)
    return True, m, out / "trace.log"
