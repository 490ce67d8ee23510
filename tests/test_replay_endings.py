"""Endings that come from outside the controller replay as the same safe stop.

Between two ticks the loop checks its child processes; when one has died it stops on a
``drive_fault`` (zero torque, then the controlword *shutdown*). Nothing in the trace makes a
replayed controller do that, so replay raises the recorded fault where the recorded safe stop
begins. The run here is a real lockstep run whose trace is cut after a tick's commands and given
the safe stop the loop sends in that case, with the fault in its metrics.json.
"""

from __future__ import annotations

import json

from helpers import NO_PLOT

from canrig.dbc.e2e import sync_counter
from canrig.firmware_py.encode import CommandFrames
from canrig.rig_sim.frames import RigFrames
from canrig.tools.replay import format_report, replay_trace
from canrig.tools.run import session
from canrig.tools.run.config import resolve


def _line(t: float, msg, d: str) -> str:
    return f"({t:.6f}) canrig {msg.arbitration_id:03X}#{msg.data.hex().upper()} {d}"


def _cut_at_a_dead_child(run, tmp_path, k: int) -> tuple:
    """*run*'s trace cut after tick *k*'s commands and given the safe stop the loop sends when
    should_abort finds a dead child there, with that fault in its metrics.json."""
    lines = (run.out_dir / "trace.log").read_text().splitlines()
    syncs = [i for i, x in enumerate(lines) if x.split()[2].startswith("080#")]
    end = syncs[k + 1]
    t = float(lines[end - 1].split()[0].strip("()"))
    c = sync_counter(k)
    tx = CommandFrames((1,))
    tail = [
        _line(t + 1e-4, tx.torque(1, 0.0, c), "T"),
        _line(t + 2e-4, tx.controlword(1, 6, c), "T"),
        _line(t + 3e-4, RigFrames((1,)).status(1, 0x0231, 0.0, 0, c), "R"),
    ]
    trace = tmp_path / "trace.log"
    trace.write_text("\n".join([*lines[:end], *tail]) + "\n")
    m = dict(run.metrics)
    detail = "rig process (pid 4242) exited with status -9; see rig.log"
    m["faults"] = [{"reason": "drive_fault", "tick": k, "node": None, "detail": detail}]
    m["trace"] = {**m["trace"], "file": "trace.log", "frames": end + len(tail)}
    m.pop("trace_digest")
    (tmp_path / "metrics.json").write_text(json.dumps(m))
    (tmp_path / "config.toml").write_text((run.out_dir / "config.toml").read_text())
    return trace, m, detail


def test_a_stop_on_a_dead_child_process_replays_as_the_same_safe_stop(tmp_path):
    run = session.run(resolve(None, {"duration_s": 0.5}), tmp_path / "run", options=NO_PLOT)
    # cut after tick 249's commands (heartbeat-free tick), as should_abort stops after tick 249
    trace, m, detail = _cut_at_a_dead_child(run, tmp_path, 249)
    report = replay_trace(trace)
    assert report.identical, format_report(report)
    assert [(f.reason, f.tick, f.detail) for f in report.faults] == [("drive_fault", 249, detail)]
    assert any("on a fault from outside the controller" in n for n in report.notes)
    # without the recorded fault the replayed controller stops without one (a plain shut-down
    # where the recorded one commanded zero torque first): a divergence in timing there
    m["faults"] = []
    (tmp_path / "metrics.json").write_text(json.dumps(m))
    other = replay_trace(trace)
    d = other.divergences[0]
    assert (d.kind, d.aspect, d.expected.msg.arbitration_id) == ("changed", "timing", 0x201)
    assert d.produced.arbitration_id == 0x301 and d.expected_tick == 249


def test_in_real_time_the_replay_checks_for_dead_children_where_the_run_did(tmp_path):
    """A real-time run at 100 Hz checks its children every quarter second of run time (every 25
    ticks, canrig.firmware_py.realtime.PROGRESS_PERIOD_S), not every 250: the replay polls there too."""
    run = session.run(
        resolve(None, {"duration_s": 0.5, "rate_hz": 100.0, "mode": "realtime", "rig": "inproc"}),
        tmp_path / "run",
        options=NO_PLOT,
    )
    assert run.metrics["faults"] == [] and run.metrics["ticks"] == 50, run.metrics["faults"]
    trace, _, detail = _cut_at_a_dead_child(run, tmp_path, 24)  # the first poll, after tick 24
    report = replay_trace(trace)
    assert report.identical, format_report(report)
    assert [(f.reason, f.tick, f.detail) for f in report.faults] == [("drive_fault", 24, detail)]
