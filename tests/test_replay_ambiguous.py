"""A replay that never cries wolf: where another node's trace cannot say whether a tick's feedback
reached the controller before the latest start, the replay tries each reading; IDENTICAL with the
reading it took, DIVERGED only when no reading matches, AMBIGUOUS (exit 3) when readings are left
that it could not try.

The traces are built deterministically from the real-time golden run (1 kHz, its drive delaying 1 %
of the encoder frames past their deadline: 27 held ticks), as a bus logger on a shared bus writes
them: in reception order, without direction marks, the late feedback of each held tick received
*before* its held command and stamped within a twentieth of a period before the latest start — as
near the deadline as a logger's clock cannot tell apart (candump's ``.log``, and the ``.asc`` that
``python -m can.logger`` writes through python-can's :class:`can.ASCWriter`). One held tick (1878)
had its SYNC go out two periods late, after its own latest start; its feedback is stamped after that
SYNC (a drive answers the SYNC), so its time stamp says late, and it is not undecidable.
"""

from __future__ import annotations

import gzip
import json
import subprocess
import sys
from pathlib import Path

import can
import pytest
from replay_ref import changed_config, first_changed_command

from canrig.tools.replay import engine, format_report, replay_trace, report_json

GOLDEN = Path(__file__).parent / "data" / "traces" / "sea-rise-fir-realtime"
P = 1e-3  # the golden run's period


def _frames() -> list[list]:
    lines = gzip.open(GOLDEN / "trace.log.gz", "rt").read().splitlines()
    return [[float(x.split()[0].strip("()")), x.split()[2]] for x in lines if x.strip()]


def _counter(frame: str, byte: int) -> int:
    return int(frame.split("#")[1][2 * byte : 2 * byte + 2], 16)


def _held(frames: list[list]) -> list[tuple[int, int, int]]:
    """``(tick, command index, late feedback index)`` of every held tick of the controller's trace
    (its late ENCODERS_1 is recorded after the held TORQUE_COMMAND_1), and the time base."""
    out, k = [], -1
    syncs = [i for i, (_, f) in enumerate(frames) if f.startswith("080#")]
    for n, i in enumerate(syncs):
        c = _counter(frames[i][1], 0)
        k += (c - 1 - k) % 240 or 240
        end = syncs[n + 1] if n + 1 < len(syncs) else len(frames)
        cmd = next((j for j in range(i + 1, end) if frames[j][1].startswith("201#")), None)
        fb = next(
            (
                j
                for j in range(i + 1, len(frames))
                if frames[j][1].startswith("181#") and _counter(frames[j][1], 6) == c
            ),
            None,
        )
        if cmd is not None and fb is not None and fb > cmd:
            out.append((k, cmd, fb))
    return out


def _base(frames: list[list]) -> float:
    k, base = -1, float("inf")
    for t, f in frames:
        if f.startswith("080#"):
            k += (_counter(f, 0) - 1 - k) % 240 or 240
            base = min(base, t - k * P)
    return base


def _late_syncs(frames: list[list]) -> int:
    """Held ticks whose SYNC itself went out after the tick's latest start (a stall): their feedback,
    after the SYNC, is late by its time stamp, not undecidable."""
    base = _base(frames)
    return sum(
        1
        for k, cmd, _ in _held(frames)
        if frames[max(j for j in range(cmd) if frames[j][1].startswith("080#"))][0] > base + (k + 1.5) * P
    )


def bus_log(path: Path, moved: int | None = None) -> Path:
    """The golden run as a logger on the bus wrote it, the late feedback of the first *moved* held
    ticks (all: ``None``) stamped 0.05 periods before the tick's latest start."""
    frames = [list(f) for f in _frames()]
    held = _held(frames)
    # the golden's own held ticks (25 when the test was written, 27 since the goldens were recorded
    # again with the RPDO deadline write): enough undecidable ticks, and fewer than the budget
    assert 10 <= len(held) <= engine.MAX_RETRIES, f"the golden run's held ticks: {len(held)}"
    base = _base(frames)
    for k, cmd, fb in held[:moved]:
        # never before the tick's own SYNC, which a drive answers: a tick whose SYNC itself went out
        # after its latest start (a stall; tick 1878 of this golden) has its feedback after the SYNC
        sync = max(j for j in range(cmd) if frames[j][1].startswith("080#"))
        frames[fb][0] = max(frames[sync][0] + 1e-6, min(base + (k + 1.5) * P - 0.05 * P, frames[cmd][0] - 1e-6))
    frames.sort(key=lambda f: f[0])  # reception order
    if path.suffix == ".asc":
        with can.ASCWriter(str(path)) as w:
            for t, f in frames:
                fid, data = f.split("#")
                w.on_message_received(
                    can.Message(
                        timestamp=t, arbitration_id=int(fid, 16), data=bytes.fromhex(data), is_extended_id=False
                    )
                )
    else:
        path.write_text("".join(f"({t:.6f}) can0 {f}\n" for t, f in frames))
    return path


@pytest.mark.parametrize("suffix", [".log", ".asc"])
def test_feedback_near_the_deadline_replays_identical_with_the_reading_taken(tmp_path, suffix):
    report = replay_trace(bus_log(tmp_path / f"bus{suffix}"), GOLDEN / "config.toml")
    assert report.identical and report.exit_code == 0, format_report(report)
    (tried,) = [a for a in report.assumed if "more replays tried" in a]
    frames = [list(f) for f in _frames()]
    n = len(_held(frames)) - _late_syncs(frames)
    assert _late_syncs(frames) == 1  # tick 1878
    assert tried.startswith(f"{n} more replays tried the other reading of ambiguous ticks; kept tick "), tried


def test_readings_left_untried_are_ambiguous_not_diverged(tmp_path, monkeypatch):
    """With a budget of 4 replays, all but 4 of the undecidable ticks keep the reading the time stamps
    suggest: the replay cannot say the controller changed, and says what the trace lacks."""
    log = bus_log(tmp_path / "bus.log")
    monkeypatch.setattr(engine, "MAX_RETRIES", 4)
    report = replay_trace(log, GOLDEN / "config.toml")
    assert report.exit_code == 3 and report.result == "ambiguous" and report.ambiguous_at is not None
    assert report.divergences and report.divergences[0].expected_tick == report.ambiguous_at
    text = format_report(report)
    line = text.splitlines()[1]
    assert line.startswith(f"AMBIGUOUS at tick {report.ambiguous_at} (t = ")
    assert "the trace lacks when the tick's feedback reached the controller" in line
    assert "the reading taken diverged at tick" in text.splitlines()[2]
    doc = report_json(report)
    assert (doc["result"], doc["exit_code"], doc["ambiguous_at"]) == ("ambiguous", 3, report.ambiguous_at)


def test_the_cli_exits_3_on_an_ambiguous_trace_and_suites_rank_it_below_diverged(tmp_path):
    """`canrig replay`'s exit status (docs/replay.md): AMBIGUOUS is 3, and in a suite ``--all`` a
    diverged trace outranks an ambiguous one."""
    log = bus_log(tmp_path / "bus.log", moved=2)
    code = """
import sys
from canrig.tools.replay import engine
engine.MAX_RETRIES = 1
from canrig.tools.cli.main import main
sys.exit(main(sys.argv[1:]))
"""
    res = subprocess.run(
        [sys.executable, "-c", code, "replay", str(log), "--config", str(GOLDEN / "config.toml"), "--json"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert res.returncode == 3, res.stdout + res.stderr
    assert json.loads(res.stdout)["result"] == "ambiguous"
    from canrig.tools.cli.replay import _WORST

    assert sorted([0, 3, 1, 2], key=_WORST.get) == [0, 3, 1, 2]


@pytest.mark.parametrize("suffix", [".log", ".asc"])
def test_a_one_percent_gain_change_still_diverges_at_the_same_frame(tmp_path, suffix):
    """No reading of the undecidable ticks matches a changed controller: DIVERGED (exit 1), at the
    frame the offline reference names for the controller's own trace."""
    cfg = GOLDEN / "config.toml"
    changed = changed_config(cfg, tmp_path, "rise", "l2", 1.01)
    tick, recorded, produced = first_changed_command(GOLDEN / "trace.log.gz", cfg, changed)
    report = replay_trace(bus_log(tmp_path / f"bus{suffix}"), changed)
    assert report.exit_code == 1 and report.result == "diverged", format_report(report)
    d = report.divergences[0]
    assert (d.kind, d.aspect, d.expected_tick) == ("changed", "values", tick), format_report(report)
    assert bytes(d.expected.msg.data) == recorded and bytes(d.produced.data) == produced
