"""Replay of a listener's log (``candump -L``) whose file order differs from the bus order.

Issue 16: of two runs on vcan0 with the same digest and the same 6 251 frames, the replay of
``candump -L``'s log said IDENTICAL once and "DIVERGED at tick 1698: TORQUE_COMMAND_1 differs" once.
candump writes frames in the order its socket received them; the kernel stamps each frame once,
when it enters the bus, and hands it to the sockets one after the other, so the controller (woken
by an encoder frame) can send its command before candump has received that encoder frame. The
log then has the command first, with the later timestamp. These tests build such logs
deterministically from the golden sea/rise-fir run (the run of the issue: 2 s; 6 251 frames then,
more since the SDO bring-up) and
check that the replay now follows the timestamps, and only where the file order contradicts them.
"""

from __future__ import annotations

import gzip
import subprocess
import sys
from pathlib import Path

import pytest

from canrig.tools.replay import replay_trace

GOLDEN = Path(__file__).parent / "data" / "traces" / "sea-rise-fir"
T0 = 1_700_000_000.0
STEP_S = 100e-6  # one frame every 100 µs, as candump would stamp a run at about 3 frames per tick


def golden_frames() -> list[str]:
    """The golden trace's frames (``ID#DATA``), in bus order."""
    text = gzip.open(GOLDEN / "trace.log.gz", "rt").read()
    return [line.split()[2] for line in text.splitlines() if line.strip()]


def candump_lines(frames: list[str]) -> list[list]:
    """``[timestamp, frame]`` per frame, stamped in bus order, as ``candump -L`` would."""
    return [[T0 + i * STEP_S, f] for i, f in enumerate(frames)]


def write_log(path: Path, lines: list[list]) -> Path:
    path.write_text("".join(f"({ts:.6f}) vcan0 {frame}\n" for ts, frame in lines))
    return path


def tick_start(lines: list[list], tick: int) -> int:
    """Index of the SYNC of *tick*."""
    seen = -1
    for i, (_, frame) in enumerate(lines):
        if frame.startswith("080#"):
            seen += 1
            if seen == tick:
                return i
    raise AssertionError(f"no tick {tick}")


def swap_lines(lines: list[list], i: int) -> None:
    """Lines *i* and *i*+1 change places, each keeping its timestamp (a reception race)."""
    lines[i], lines[i + 1] = lines[i + 1], lines[i]


def command_after_feedback(lines: list[list], tick: int) -> int:
    """Index of the ENCODERS_1 frame of *tick* (the TORQUE_COMMAND_1 computed from it follows)."""
    i = tick_start(lines, tick)
    while not lines[i][1].startswith("181#"):
        i += 1
    assert lines[i + 1][1].startswith("201#")
    return i


def test_command_received_before_its_feedback_replays_identical(tmp_path):
    """The interleaving of the issue: TORQUE_COMMAND_1 of tick 1698 logged before the ENCODERS_1
    frame it was computed from, the timestamps still in bus order."""
    lines = candump_lines(golden_frames())
    swap_lines(lines, command_after_feedback(lines, 1698))
    report = replay_trace(write_log(tmp_path / "candump.log", lines), GOLDEN / "config.toml")
    assert report.identical, report.divergences
    assert report.ticks_compared == 2000 and report.frames_in_trace == len(lines)
    (note,) = [n for n in report.notes if "timestamp order" in n]
    assert note.startswith("2 frames were written out of timestamp order")


def test_the_same_file_order_with_its_own_timestamps_still_diverges(tmp_path):
    """Control: a log whose timestamps agree with that file order (the command really went out
    before the feedback) is a different run, and the replay says so exactly as the issue saw it."""
    lines = candump_lines(golden_frames())
    i = command_after_feedback(lines, 1698)
    lines[i][1], lines[i + 1][1] = lines[i + 1][1], lines[i][1]  # frames swapped, timestamps not
    proc = subprocess.run(
        [sys.executable, "-m", "canrig.tools.cli.main", "replay", str(write_log(tmp_path / "c.log", lines)),
         "--config", str(GOLDEN / "config.toml")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 1, proc.stderr
    assert "DIVERGED at tick 1698 (t = 1.698 s): TORQUE_COMMAND_1 differs" in proc.stdout


def test_reply_received_before_its_sync_replays_identical(tmp_path):
    """The other race: the rig answered SYNC k+1 and candump received the answer before the SYNC."""
    lines = candump_lines(golden_frames())
    for tick in (10, 700, 1500):
        swap_lines(lines, tick_start(lines, tick))
    report = replay_trace(write_log(tmp_path / "candump.log", lines), GOLDEN / "config.toml")
    assert report.identical, report.divergences
    assert any(n.startswith("6 frames were written out of timestamp order") for n in report.notes)


def test_in_order_log_is_not_reordered(tmp_path):
    report = replay_trace(write_log(tmp_path / "c.log", candump_lines(golden_frames())), GOLDEN / "config.toml")
    assert report.identical
    assert not [n for n in report.notes if "timestamp" in n]


@pytest.mark.parametrize("jump_s", [5.0, 3600.0])
def test_clock_step_back_is_not_a_reordering(tmp_path, jump_s):
    """Timestamps that step back by more than a reception race (the host clock was set back while
    candump ran): the file order is kept, and the report says why."""
    lines = candump_lines(golden_frames())
    for line in lines[3000:]:
        line[0] -= jump_s
    report = replay_trace(write_log(tmp_path / "c.log", lines), GOLDEN / "config.toml")
    assert report.identical, report.divergences
    assert any("replayed in file order" in n for n in report.notes)
