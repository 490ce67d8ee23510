"""Recording: --trace picks path and format, every frame is counted where sent and where recorded,
and Ctrl-C leaves a complete, readable trace and run folder."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import can
import pytest
from helpers import assert_drives_shut_down_last, sigint_default

from canrig.tools.cli.main import main
from canrig.tools.replay import replay_trace
from canrig.tools.run.interrupts import InterruptGuard
from canrig.tools.trace.recorder import digest_frames, reconcile


@pytest.mark.parametrize("name", ["t.log", "t.log.gz", "t.asc", "t.blf", "t.csv", "sub/dir/t.csv.gz"])
def test_trace_flag_picks_path_and_format(tmp_path, name):
    out, trace = tmp_path / "run", tmp_path / "elsewhere" / name
    assert main(["run", "--duration", "0.2", "--out", str(out), "--trace", str(trace), "--quiet"]) == 0
    assert not (out / "trace.log").exists()
    m = json.loads((out / "metrics.json").read_text())
    frames = list(can.LogReader(str(trace)))
    assert len(frames) == m["trace"]["frames"] and digest_frames(frames) == m["trace_digest"]
    assert m["trace"]["file"] == str(trace.resolve()) and m["trace"]["format"] == "." + name.split(".", 1)[1]
    assert m["trace"]["reconciliation"]["ok"]
    assert replay_trace(trace, out / "config.toml").identical


def test_the_default_trace_is_in_the_run_folder(sea_run):
    assert sea_run.metrics["trace"]["file"] == "trace.log" and sea_run.metrics["trace"]["format"] == ".log"


def test_unknown_trace_suffix_exits_2(tmp_path, capsys):
    assert main(["run", "--duration", "0.1", "--trace", str(tmp_path / "t.txt"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--trace" in err and "'.txt'" in err and ".log.gz" in err


def test_counts_reconcile_per_message(sea_run):
    m = sea_run.metrics
    r = m["trace"]["reconciliation"]
    assert r["ok"] and r["mismatches"] == {}
    assert r["controller_sent"] == sum(m["frames"]["sent"].values())
    assert r["rig_sent"] == sum(m["rig"]["frames_sent"].values())
    assert r["sent"] == r["recorded"] == m["trace"]["frames"]


def test_reconcile_names_what_was_lost():
    r = reconcile(
        {"SYNC": 10, "TORQUE_COMMAND_1": 10}, {"ENCODERS_1": 10}, {"SYNC": 10, "TORQUE_COMMAND_1": 9, "ENCODERS_1": 10}
    )
    assert not r["ok"] and r["mismatches"] == {"TORQUE_COMMAND_1": {"sent": 10, "recorded": 9}}
    assert (r["sent"], r["recorded"]) == (30, 29)


# -- Ctrl-C ------------------------------------------------------------------------------------
def _sigint() -> None:
    os.kill(os.getpid(), signal.SIGINT)


def test_guard_holds_sigint_until_a_checkpoint():
    before = signal.getsignal(signal.SIGINT)
    with InterruptGuard() as guard:
        guard.checkpoint()  # the run has safe points: arm
        _sigint()
        assert guard.interrupted
        with pytest.raises(KeyboardInterrupt):
            guard.checkpoint()
        _sigint()  # after delivery: counted, never raised again
        guard.checkpoint()
        assert guard.received == 2
    assert signal.getsignal(signal.SIGINT) is before  # the handler the guard found is back


def test_guard_raises_an_undelivered_interrupt_on_exit_and_a_second_one_at_once():
    with pytest.raises(KeyboardInterrupt), InterruptGuard() as guard:
        guard.hold()
        _sigint()
        _sigint()  # held: the trace is being flushed
    with pytest.raises(KeyboardInterrupt), InterruptGuard() as guard:
        guard.checkpoint()
        _sigint()
        _sigint()  # nothing reached a checkpoint: the user insists
    with pytest.raises(KeyboardInterrupt), InterruptGuard():
        _sigint()  # code without checkpoints: SIGINT acts at once, as without the guard


def _interrupt_a_run(tmp_path, signals: int):
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "canrig.tools.cli.main", "run", "--duration", "60", "--out", str(out), "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=sigint_default,
    )
    try:
        deadline = time.monotonic() + 120
        while not ((out / "trace.log").exists() and (out / "trace.log").stat().st_size > 0):
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        if signals > 1:
            # the first Ctrl-C took effect once the run folder is being written (metrics.json first,
            # plot.png last): the others arrive while it is written, and are counted, not obeyed
            while not (out / "metrics.json").exists() and proc.poll() is None:
                time.sleep(0.01)
            for _ in range(signals - 1):
                if proc.poll() is None:
                    proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, stdout, stderr, out


@pytest.mark.parametrize("signals", [1, 3])
def test_ctrl_c_leaves_a_complete_trace_and_run_folder(tmp_path, signals):
    code, _stdout, stderr, out = _interrupt_a_run(tmp_path, signals)
    assert code == 130, stderr
    assert "Traceback" not in stderr and "interrupted" in stderr
    for name in ("metrics.json", "config.toml", "samples.csv", "plot.png", "trace.log"):
        assert (out / name).stat().st_size > 0, name
    m = json.loads((out / "metrics.json").read_text())
    assert m["interrupted"] and not m["completed"] and 0 < m["ticks"] < 60000
    frames = list(can.LogReader(str(out / "trace.log")))
    assert len(frames) == m["trace"]["frames"] and digest_frames(frames) == m["trace_digest"]
    assert m["trace"]["reconciliation"]["ok"], m["trace"]["reconciliation"]
    # drive shut down: the controlword, then the status answering it last (frames that arrived
    # after the interrupt are recorded after the controlword: the safe stop goes out at once)
    assert_drives_shut_down_last(frames)
    report = replay_trace(out / "trace.log")
    # interrupted between two ticks, or during one (its SYNC out, its command not yet computed)
    assert report.identical and report.ticks_compared in (m["ticks"], m["ticks"] + 1)
    assert any("interrupted" in n for n in report.notes)
