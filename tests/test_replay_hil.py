"""Hardware in the loop, and traces canrig did not record.

The bench (:mod:`canrig.tools.measure.hil`): a python-can-remote server, a standalone ``canrig rig``
whose bus comes from python-can's configuration (environment, no bus flags), three
``python -m can.logger`` processes recording the bus (candump text, Vector ASC, Vector BLF), and
the controller as ``canrig run --rig none -i remote -c URL --mode realtime``. Its own trace and each
logger's replay identical with the run's configuration; a candump ``-l`` version of the bus (no
direction marks, absolute time stamps, another node's frames, a second channel) too; a 1 % gain
change diverges at the frame the offline reference names, in every one of them.
"""

from __future__ import annotations

import pytest
from replay_ref import changed_config, first_changed_command

from canrig.tools.measure.hil import hil_run
from canrig.tools.replay import format_report, replay_trace
from canrig.tools.replay.report import EXACT_CHECKS
from canrig.tools.trace.reader import read_trace

FORMATS = ("log", "asc", "blf")


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    # 250 Hz, a rate a loaded 2-core machine keeps; a host stall long enough for the drive's SYNC
    # watchdog or the controller's feedback watchdog can still end a run early, and then the bench
    # runs again at 100, then 50 Hz (for 6 s there: the tests below want a run of over 100 ticks)
    for rate in (250.0, 100.0, 50.0):
        out = tmp_path_factory.mktemp(f"hil-{rate:g}")
        loggers = [out / f"can-logger.{fmt}" for fmt in FORMATS]
        got = hil_run(
            {"mode": "realtime", "rate_hz": rate, "duration_s": max(2.0, 300 / rate)},
            out / "run",
            logger_traces=loggers,
            rig_sched_fifo=10,
        )
        if got.outcome.metrics["ticks"] > 100:
            break
    return got.outcome, dict(zip(FORMATS, loggers))


def test_the_run_is_hardware_in_the_loop(bench):
    outcome, _ = bench
    m = outcome.metrics
    assert m["rig_mode"] == "none" and m["bus"] == "external" and m["mode"] == "realtime"
    assert "children" not in m  # canrig started no process
    assert m["ticks"] > 100, m["faults"]


def test_its_own_trace_replays_identical_with_the_rig_none_start_up(bench):
    outcome, _ = bench
    report = replay_trace(outcome.out_dir / "trace.log")
    assert report.identical, format_report(report)
    assert any(a.startswith("boot: reset") for a in report.assumed)
    assert all(a == b if k in EXACT_CHECKS else b <= a for k, a, b in report.checks), report.checks
    assert report.frames_compared == sum(outcome.metrics["frames"]["sent"].values())


@pytest.mark.parametrize("fmt", FORMATS)
def test_each_loggers_trace_replays_identical(bench, fmt):
    outcome, loggers = bench
    own = replay_trace(outcome.out_dir / "trace.log")
    report = replay_trace(loggers[fmt], outcome.out_dir / "config.toml")
    assert report.identical, format_report(report)
    assert (report.ticks_compared, report.frames_compared) == (own.ticks_compared, own.frames_compared)
    assert any("recorded by another node" in a for a in report.assumed)


def _candump(bench, tmp_path):
    """The bus as ``candump -l can0`` would log it on a bus shared with another node (ids 0x123 and
    0x705, not in the DBC) and with a second interface's frames in the same file (``can1``)."""
    _, loggers = bench
    lines = []
    for n, f in enumerate(read_trace(loggers["log"])):
        msg = f.msg
        ts = msg.timestamp
        lines.append(f"({ts:.6f}) can0 {msg.arbitration_id:03X}#{bytes(msg.data).hex().upper()}")
        if n % 7 == 0:
            lines.append(f"({ts:.6f}) can0 123#{n % 256:02X}00FF")
        if n % 50 == 0:
            lines.append(f"({ts:.6f}) can0 705#05")
        if n % 11 == 0:
            lines.append(f"({ts:.6f}) can1 181#{bytes(8).hex().upper()}")
    path = tmp_path / "candump-2026-01-01_120000.log"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_candump_log_of_a_shared_bus_replays_identical(bench, tmp_path):
    outcome, _ = bench
    path = _candump(bench, tmp_path)
    report = replay_trace(path, outcome.out_dir / "config.toml")
    assert report.identical, format_report(report)
    assert set(report.unknown_ids) == {"0x123", "0x705"} and set(report.other_channels) == {"can1"}
    text = format_report(report)
    assert "ids not in the DBC (other nodes), counted and not fed: 0x123 x" in text
    assert "frames on other channels, counted and not fed: can1 x" in text
    assert "assumed: the controller's channel is can0" in text
    assert report.frames_compared == replay_trace(outcome.out_dir / "trace.log").frames_compared


def test_a_one_percent_gain_change_diverges_at_the_same_frame_in_every_trace(bench, tmp_path):
    outcome, loggers = bench
    trace, cfg = outcome.out_dir / "trace.log", outcome.out_dir / "config.toml"
    changed = changed_config(cfg, tmp_path, "rise", "beta", 1.01)
    tick, recorded, produced = first_changed_command(trace, cfg, changed)
    for path in [trace, *loggers.values(), _candump(bench, tmp_path)]:
        report = replay_trace(path, changed)
        assert report.exit_code == 1, path
        d = report.divergences[0]
        assert (d.kind, d.aspect, d.expected_tick) == ("changed", "values", tick), (path, format_report(report))
        assert bytes(d.expected.msg.data) == recorded and bytes(d.produced.data) == produced


def test_the_loggers_saw_every_frame_of_the_run(bench):
    outcome, loggers = bench
    from collections import Counter

    from canrig.tools.replay.frames import is_controller_frame

    own = [f.msg for f in read_trace(outcome.out_dir / "trace.log")]
    key = lambda m: (m.arbitration_id, bytes(m.data))  # noqa: E731
    for fmt, path in loggers.items():
        frames = [f.msg for f in read_trace(path)]
        # every frame of the controller's trace, in the bus's order (which may differ from the
        # controller's around late feedback); more only before the controller's first frame (the
        # drive's heartbeat runs on its own timer from power-on) and after its last (a drive's answer
        # that came when the controller no longer listened)
        extra = Counter(map(key, frames)) - Counter(map(key, own))
        assert not Counter(map(key, own)) - Counter(map(key, frames)), fmt
        ctrl = [i for i, m in enumerate(frames) if is_controller_frame(m)]
        outside = Counter(map(key, frames[: ctrl[0]] + frames[ctrl[-1] + 1 :]))
        assert not extra - outside, (fmt, extra)
