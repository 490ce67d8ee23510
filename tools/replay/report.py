"""The result of a replay, as text for a person and as JSON for a script."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tools.replay.bus import Divergence
from tools.replay.frames import decode_signals, frame_text, message_name, signals_text

__all__ = ["ReplayReport", "format_report", "report_json"]


@dataclass
class ReplayReport:
    """Everything :func:`tools.replay.engine.replay_trace` found."""

    trace: Path
    config: Path
    plant: str
    law: str
    rate_hz: float
    frames_in_trace: int
    ticks_in_trace: int
    controller_frames_in_trace: int
    inputs_in_trace: int
    ticks_compared: int
    frames_compared: int
    frames_identical: int
    inputs_fed: int
    divergences: list[Divergence]
    unknown_ids: Counter = field(default_factory=Counter)
    rejected: dict[str, int] = field(default_factory=dict)
    faults: list[dict[str, Any]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    interrupted: bool = False
    all_divergences: bool = False

    @property
    def identical(self) -> bool:
        """Every recorded controller frame was produced, byte for byte, and nothing else."""
        return not self.divergences and not self.interrupted

    @property
    def exit_code(self) -> int:
        """0 identical, 1 diverged, 130 interrupted by Ctrl-C."""
        if self.interrupted:
            return 130
        return 1 if self.divergences else 0

    def time_of(self, tick: int | None) -> float | None:
        """Nominal time of *tick* (s)."""
        return None if tick is None or tick < 0 else tick / self.rate_hz


def _where(report: ReplayReport, d: Divergence) -> str:
    if d.expected is None:
        return ""
    ts = d.expected.msg.timestamp
    return f"[{report.trace.name}:{d.expected.line}, stamped {ts:.6f}]"


def _tick_text(report: ReplayReport, tick: int | None) -> str:
    if tick is None or tick < 0:
        return "start-up (before tick 0)"
    return f"tick {tick} (t = {report.time_of(tick):.3f} s)"


_KIND = {
    "changed": "differs",
    "missing": "recorded, not produced",
    "extra": "produced, not recorded",
    "unproduced": "recorded, never produced",
}


def _divergence_lines(report: ReplayReport, d: Divergence) -> list[str]:
    msg = d.expected.msg if d.expected is not None else d.produced
    name = message_name(msg) if msg is not None else "?"
    tick = d.expected_tick if d.kind in ("changed", "missing", "unproduced") else d.tick
    head = f"{_tick_text(report, tick)}: {name} {_KIND[d.kind]}"
    if d.kind == "unproduced":
        head += f" ({d.count} recorded controller frames left when the controller stopped, at its tick {d.tick})"
    elif d.kind == "changed" and d.expected_tick != d.tick:
        head += f" (the controller was at tick {d.tick})"
    lines = [head]
    if d.expected is not None:
        lines.append(f"  recorded  {frame_text(d.expected.msg):<22} {signals_text(d.expected.msg)}  {_where(report, d)}")
    else:
        lines.append(f"  recorded  {'(nothing here)':<22}")
    if d.produced is not None:
        lines.append(f"  produced  {frame_text(d.produced):<22} {signals_text(d.produced)}")
    else:
        lines.append(f"  produced  {'(nothing)':<22}")
    return lines


def format_report(report: ReplayReport) -> str:
    """The report as text (what ``canrig replay`` prints)."""
    out = [f"replay of {report.trace} ({report.frames_in_trace} frames, {report.ticks_in_trace} ticks) "
           f"with {report.config} ({report.plant} / {report.law}, {report.rate_hz:g} Hz)"]
    compared = (f"{report.ticks_compared} ticks, {report.frames_compared} controller frames compared byte for byte "
                f"({report.frames_identical} identical), {report.inputs_fed} of {report.inputs_in_trace} recorded "
                f"inputs fed")
    if report.interrupted:
        out.append(f"INTERRUPTED (Ctrl-C) after {compared}")
    elif report.identical:
        out.append(f"IDENTICAL: {compared}")
    elif not report.all_divergences:
        d = report.divergences[0]
        out.append("DIVERGED at " + _divergence_lines(report, d)[0])
        out.extend(_divergence_lines(report, d)[1:])
        first = d.expected_tick if d.expected_tick is not None else d.tick
        out.append(f"identical before it: {max(first, 0)} ticks, {report.frames_identical} controller frames; "
                   f"{report.inputs_fed} recorded inputs fed")
    else:
        kinds = Counter(d.kind for d in report.divergences)
        ticks = [d.expected_tick if d.expected_tick is not None else d.tick for d in report.divergences]
        out.append(f"DIVERGED: {len(report.divergences)} divergences ("
                   + ", ".join(f"{k} {v}" for k, v in sorted(kinds.items()))
                   + f") from tick {min(ticks)} to tick {max(ticks)}")
        for n, d in enumerate(report.divergences, 1):
            lines = _divergence_lines(report, d)
            out.append(f"{n}. {lines[0]}")
            out.extend(lines[1:])
        out.append(f"in all: {compared}")
    if report.unknown_ids:
        out.append("frames with ids not in the DBC, fed to the controller (which ignores them): "
                   + ", ".join(f"{k} x{v}" for k, v in sorted(report.unknown_ids.items())))
    if report.rejected:
        out.append("frames the controller rejected: " + ", ".join(f"{k} {v}" for k, v in sorted(report.rejected.items())))
    for f in report.faults:
        out.append(f"controller fault during replay: {f['reason']} at tick {f.get('tick')}: {f.get('detail', '')}")
    for note in report.notes:
        out.append(f"note: {note}")
    return "\n".join(out)


def _frame_json(report: ReplayReport, msg: Any, line: int | None = None) -> dict[str, Any]:
    out: dict[str, Any] = {"frame": frame_text(msg), "message": message_name(msg), "signals": decode_signals(msg)}
    if line is not None:
        out["line"] = line
        out["timestamp"] = msg.timestamp
    return out


def report_json(report: ReplayReport) -> dict[str, Any]:
    """The report as a JSON-able document (``canrig replay --json``)."""
    divs = []
    for d in report.divergences:
        tick = d.expected_tick if d.expected_tick is not None else d.tick
        divs.append({
            "kind": d.kind,
            "tick": tick,
            "t_s": report.time_of(tick),
            "controller_tick": d.tick,
            "message": message_name(d.expected.msg if d.expected is not None else d.produced),
            "expected": None if d.expected is None else _frame_json(report, d.expected.msg, d.expected.line),
            "produced": None if d.produced is None else _frame_json(report, d.produced),
            "count": d.count,
        })
    return {
        "trace": str(report.trace),
        "config": str(report.config),
        "plant": report.plant,
        "law": report.law,
        "rate_hz": report.rate_hz,
        "result": "interrupted" if report.interrupted else ("identical" if report.identical else "diverged"),
        "exit_code": report.exit_code,
        "frames_in_trace": report.frames_in_trace,
        "ticks_in_trace": report.ticks_in_trace,
        "controller_frames_in_trace": report.controller_frames_in_trace,
        "inputs_in_trace": report.inputs_in_trace,
        "ticks_compared": report.ticks_compared,
        "frames_compared": report.frames_compared,
        "frames_identical": report.frames_identical,
        "inputs_fed": report.inputs_fed,
        "unknown_ids": dict(sorted(report.unknown_ids.items())),
        "rejected": dict(sorted(report.rejected.items())),
        "faults": report.faults,
        "notes": report.notes,
        "divergences": divs,
    }
