"""The rig replay's report (``canrig replay --rig``): its types (:class:`RigReplayReport`, one
:class:`RigDivergence` per place the rig differs), and the report as text for a person and as JSON
for a script. :mod:`canrig.tools.replay.rig` fills it.

The same layout as ``canrig replay``'s (:mod:`canrig.tools.replay.report`): the first divergence
with its tick and time, the recorded and produced frames with their signals and where the recorded
one is in the trace, then the signals that differ with both values.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can

from canrig.tools.replay.frames import decode_signals, frame_text, message_name, signals_text
from canrig.tools.trace.reader import TraceFrame

__all__ = ["RigDivergence", "RigReplayReport", "format_rig_report", "rig_report_json"]


@dataclass
class RigDivergence:
    """One place where the replayed rig differs from the recorded one.

    :ivar kind: ``changed`` (same place, other bytes), ``missing`` (recorded, not produced),
        ``extra`` (produced, not recorded).
    :ivar tick: the tick of the recorded frame (``changed``/``missing``) or of the controller frame
        the rig was answering (``extra``); -1 before the first SYNC.
    :ivar expected: the recorded rig frame (``None`` for ``extra``).
    :ivar produced: the frame the replayed rig sent (``None`` for ``missing``).
    :ivar signals: ``(signal, recorded, produced)`` of every signal that differs (``changed``).
    :ivar count: frames this entry stands for (``missing`` at the end of the replay).
    """

    kind: str
    tick: int
    expected: TraceFrame | None
    produced: can.Message | None
    signals: list[tuple[str, Any, Any]] = field(default_factory=list)
    count: int = 1


@dataclass
class RigReplayReport:
    """Everything :func:`canrig.tools.replay.rig.replay_rig` found."""

    trace: Path
    config: Path
    plant: str
    law: str
    rate_hz: float
    frames_in_trace: int
    ticks_in_trace: int
    rig_frames_in_trace: int
    inputs_in_trace: int
    ticks_compared: int
    frames_compared: int
    frames_identical: int
    inputs_fed: int
    divergences: list[RigDivergence]
    notes: list[str] = field(default_factory=list)
    all_divergences: bool = False
    #: Rig frames of the trace left out of the comparison: a real-time drive's own heartbeats.
    rig_frames_not_compared: int = 0

    @property
    def identical(self) -> bool:
        """The rig produced every recorded rig frame, byte for byte, and nothing else."""
        return not self.divergences

    @property
    def exit_code(self) -> int:
        """0 identical, 1 diverged."""
        return 1 if self.divergences else 0

    def time_of(self, tick: int) -> float | None:
        """Nominal time of *tick* (s)."""
        return None if tick < 0 else tick / self.rate_hz


_KIND = {"changed": "differs", "missing": "recorded, not produced", "extra": "produced, not recorded"}


def _tick_text(report: RigReplayReport, tick: int) -> str:
    if tick < 0:
        return "start-up (before tick 0)"
    return f"tick {tick} (t = {tick / report.rate_hz:.3f} s)"


def _divergence_lines(report: RigReplayReport, d: RigDivergence) -> list[str]:
    msg = d.expected.msg if d.expected is not None else d.produced
    name = message_name(msg) if msg is not None else "?"
    head = f"{_tick_text(report, d.tick)}: {name} {_KIND[d.kind]}"
    if d.count > 1:
        head += f" ({d.count} recorded rig frames left when the controller's frames ran out)"
    lines = [head]
    if d.expected is not None:
        where = f"[{report.trace.name}:{d.expected.line}, stamped {d.expected.msg.timestamp:.6f}]"
        lines.append(f"  recorded  {frame_text(d.expected.msg):<22} {signals_text(d.expected.msg)}  {where}")
    else:
        lines.append(f"  recorded  {'(nothing here)':<22}")
    if d.produced is not None:
        lines.append(f"  produced  {frame_text(d.produced):<22} {signals_text(d.produced)}")
    else:
        lines.append(f"  produced  {'(nothing)':<22}")
    if d.signals:
        lines.append(
            "  differs in " + ", ".join(f"{sig} (recorded {rec}, produced {prod})" for sig, rec, prod in d.signals)
        )
    return lines


def format_rig_report(report: RigReplayReport) -> str:
    """The report as text (what ``canrig replay --rig`` prints)."""
    out = [
        f"rig replay of {report.trace} ({report.frames_in_trace} frames, {report.ticks_in_trace} ticks) "
        f"with {report.config} ({report.plant} / {report.law}, {report.rate_hz:g} Hz): the rig driven by "
        "the recorded controller frames"
    ]
    compared = (
        f"{report.ticks_compared} ticks, {report.frames_compared} rig frames compared byte for byte "
        f"({report.frames_identical} identical), {report.inputs_fed} of {report.inputs_in_trace} recorded "
        "inputs fed"
    )
    if report.identical:
        out.append(f"IDENTICAL: {compared}")
    elif not report.all_divergences:
        lines = _divergence_lines(report, report.divergences[0])
        out.append("DIVERGED at " + lines[0])
        out.extend(lines[1:])
        out.append(
            f"identical before it: {report.ticks_compared} ticks, {report.frames_identical} rig frames; "
            f"{report.inputs_fed} recorded inputs fed"
        )
    else:
        ticks = [d.tick for d in report.divergences]
        out.append(f"DIVERGED: {len(report.divergences)} divergences from tick {min(ticks)} to tick {max(ticks)}")
        for n, d in enumerate(report.divergences, 1):
            lines = _divergence_lines(report, d)
            out.append(f"{n}. {lines[0]}")
            out.extend(lines[1:])
        out.append(f"in all: {compared}")
    out.extend(f"note: {note}" for note in report.notes)
    return "\n".join(out)


def _frame_json(msg: can.Message, line: int | None = None) -> dict[str, Any]:
    out: dict[str, Any] = {"frame": frame_text(msg), "message": message_name(msg), "signals": decode_signals(msg)}
    if line is not None:
        out["line"] = line
        out["timestamp"] = msg.timestamp
    return out


def _name(d: RigDivergence) -> str:
    msg = d.expected.msg if d.expected is not None else d.produced
    return message_name(msg) if msg is not None else "?"


def rig_report_json(report: RigReplayReport) -> dict[str, Any]:
    """The report as a JSON-able document (``canrig replay --rig --json``)."""
    return {
        "trace": str(report.trace),
        "config": str(report.config),
        "replayed": "rig",
        "plant": report.plant,
        "law": report.law,
        "rate_hz": report.rate_hz,
        "result": "identical" if report.identical else "diverged",
        "exit_code": report.exit_code,
        "frames_in_trace": report.frames_in_trace,
        "ticks_in_trace": report.ticks_in_trace,
        "rig_frames_in_trace": report.rig_frames_in_trace,
        "inputs_in_trace": report.inputs_in_trace,
        "ticks_compared": report.ticks_compared,
        "frames_compared": report.frames_compared,
        "frames_identical": report.frames_identical,
        "inputs_fed": report.inputs_fed,
        "notes": report.notes,
        "divergences": [
            {
                "kind": d.kind,
                "tick": d.tick,
                "t_s": report.time_of(d.tick),
                "message": _name(d),
                "expected": None if d.expected is None else _frame_json(d.expected.msg, d.expected.line),
                "produced": None if d.produced is None else _frame_json(d.produced),
                "signals": [{"signal": s, "recorded": r, "produced": p} for s, r, p in d.signals],
                "count": d.count,
            }
            for d in report.divergences
        ],
    }
