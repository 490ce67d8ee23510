"""The result of a replay, as text for a person and as JSON for a script."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from canrig.runtime.faults import Fault
from canrig.tools.replay.bus import Divergence
from canrig.tools.replay.frames import decode_signals, frame_text, message_name, signals_text

__all__ = ["EXACT_CHECKS", "ReplayReport", "cross_check", "difference_text", "format_report", "report_json"]


@dataclass
class ReplayReport:
    """Everything :func:`canrig.tools.replay.engine.replay_trace` found."""

    trace: Path
    config: Path
    plant: str
    law: str
    mode: str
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
    other_channels: Counter = field(default_factory=Counter)
    rejected: dict[str, int] = field(default_factory=dict)
    faults: list[Fault] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    #: What the replay assumed about the trace (how it was recorded, started, timed).
    assumed: list[str] = field(default_factory=list)
    #: ``(name, recorded, replayed)``: the recorded run's counts in metrics.json against the replay's.
    checks: list[tuple[str, Any, Any]] = field(default_factory=list)
    interrupted: bool = False
    all_divergences: bool = False
    #: Recorded ticks before the first divergence's tick.
    ticks_before_first: int = 0
    #: The run's bus profile (the DBC its frames are decoded with).
    profile: str = "canrig"
    #: AMBIGUOUS: the latest tick before the first divergence whose reading (feedback in time, or the
    #: command held) the trace cannot decide and whose other reading was not tried; ``None`` otherwise.
    ambiguous_at: int | None = None
    #: Every such tick.
    ambiguous_untried: list[int] = field(default_factory=list)
    #: The trace's clock uncertainty (s): how far its stamps may stray from the controller's clock.
    clock_spread_s: float | None = None

    @property
    def identical(self) -> bool:
        """Every recorded controller frame was produced, byte for byte, and nothing else."""
        return not self.divergences and not self.interrupted

    @property
    def ambiguous(self) -> bool:
        """The reading the replay took diverged, and the trace allows readings it could not try:
        neither identical nor diverged."""
        return bool(self.divergences) and self.ambiguous_at is not None and not self.interrupted

    @property
    def result(self) -> str:
        """``identical``, ``diverged``, ``ambiguous`` or ``interrupted``."""
        if self.interrupted:
            return "interrupted"
        if self.ambiguous:
            return "ambiguous"
        return "diverged" if self.divergences else "identical"

    @property
    def exit_code(self) -> int:
        """0 identical, 1 diverged, 3 ambiguous, 130 interrupted by Ctrl-C."""
        return {"interrupted": 130, "ambiguous": 3, "diverged": 1}.get(self.result, 0)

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


def difference_text(d: Divergence, profile: str = "canrig") -> str:
    """How the produced frame differs from the recorded one: ``in timing (...)`` or ``in values (...)``."""
    if d.kind != "changed" or d.expected is None or d.produced is None:
        return "in timing"
    exp, got = d.expected.msg, d.produced
    if d.aspect == "timing":
        if exp.arbitration_id != got.arbitration_id:
            return f"in timing (the controller sent {message_name(got)} here)"
        a, b = decode_signals(exp, profile), decode_signals(got, profile)
        key = "counter" if "counter" in a else "sync_counter"
        if isinstance(a, dict) and isinstance(b, dict) and key in a and key in b:
            return f"in timing (recorded {key} {a[key]}, produced {b[key]}: another tick)"
        return "in timing"
    a, b = decode_signals(exp, profile), decode_signals(got, profile)
    if isinstance(a, dict) and isinstance(b, dict):
        changed = [f"{k} {a[k]} -> {b.get(k)}" for k in a if k != "crc" and a[k] != b.get(k)]
        if changed:
            return "in values (" + ", ".join(changed) + ")"
    return "in values"


def _divergence_lines(report: ReplayReport, d: Divergence) -> list[str]:
    msg = d.expected.msg if d.expected is not None else d.produced
    name = message_name(msg) if msg is not None else "?"
    tick = d.expected_tick if d.kind in ("changed", "missing", "unproduced") else d.tick
    head = f"{_tick_text(report, tick)}: {name} {_KIND[d.kind]} {difference_text(d, report.profile)}"
    if d.kind == "unproduced":
        head += f" ({d.count} recorded controller frames left when the controller stopped, at its tick {d.tick})"
    elif d.kind == "changed" and d.expected_tick != d.tick:
        head += f" (the controller was at tick {d.tick})"
    lines = [head]
    if d.expected is not None:
        lines.append(
            f"  recorded  {frame_text(d.expected.msg):<22} {signals_text(d.expected.msg, report.profile)}  "
            f"{_where(report, d)}"
        )
    else:
        lines.append(f"  recorded  {'(nothing here)':<22}")
    if d.produced is not None:
        lines.append(f"  produced  {frame_text(d.produced):<22} {signals_text(d.produced, report.profile)}")
    else:
        lines.append(f"  produced  {'(nothing)':<22}")
    return lines


def _ambiguous_lines(report: ReplayReport) -> list[str]:
    k = report.ambiguous_at
    ticks = report.ambiguous_untried
    spread = "" if report.clock_spread_s is None else f" (its clock strays up to {1e3 * report.clock_spread_s:.3f} ms)"
    d = report.divergences[0]
    return [
        f"AMBIGUOUS at {_tick_text(report, k)}: the trace lacks when the tick's feedback reached the controller"
        f"{spread}: whether it came before the latest start or the command was held cannot be read from it; "
        f"{len(ticks)} such tick{'' if len(ticks) == 1 else 's'} before the divergence leave a reading untried "
        f"({_ticks_list(ticks)})",
        "the reading taken diverged at " + _divergence_lines(report, d)[0],
        *_divergence_lines(report, d)[1:],
    ]


def _ticks_list(ticks: list[int]) -> str:
    shown = ", ".join(str(k) for k in ticks[-8:])
    return ("..., " if len(ticks) > 8 else "") + shown


def format_report(report: ReplayReport) -> str:
    """The report as text (what ``canrig replay`` prints)."""
    out = [
        f"replay of {report.trace} ({report.frames_in_trace} frames, {report.ticks_in_trace} ticks) "
        f"with {report.config} ({report.plant} / {report.law}, {report.mode}, {report.rate_hz:g} Hz)"
    ]
    compared = (
        f"{report.ticks_compared} ticks, {report.frames_compared} controller frames compared byte for byte "
        f"({report.frames_identical} identical), {report.inputs_fed} of {report.inputs_in_trace} recorded "
        f"inputs fed"
    )
    if report.interrupted:
        out.append(f"INTERRUPTED (Ctrl-C) after {compared}")
    elif report.identical:
        out.append(f"IDENTICAL: {compared}")
    elif report.ambiguous:
        out.extend(_ambiguous_lines(report))
    elif not report.all_divergences:
        d = report.divergences[0]
        out.append("DIVERGED at " + _divergence_lines(report, d)[0])
        out.extend(_divergence_lines(report, d)[1:])
        out.append(
            f"identical before it: {report.ticks_before_first} ticks, {report.frames_identical} controller "
            f"frames; {report.inputs_fed} recorded inputs fed"
        )
    else:
        kinds = Counter(d.kind for d in report.divergences)
        ticks = [d.expected_tick if d.expected_tick is not None else d.tick for d in report.divergences]
        out.append(
            f"DIVERGED: {len(report.divergences)} divergences ("
            + ", ".join(f"{k} {v}" for k, v in sorted(kinds.items()))
            + f") from tick {min(ticks)} to tick {max(ticks)}"
        )
        for n, d in enumerate(report.divergences, 1):
            lines = _divergence_lines(report, d)
            out.append(f"{n}. {lines[0]}")
            out.extend(lines[1:])
        out.append(f"in all: {compared}")
    if report.unknown_ids:
        out.append(
            "frames with ids not in the DBC (other nodes), counted and not fed: "
            + ", ".join(f"{k} x{v}" for k, v in sorted(report.unknown_ids.items()))
        )
    if report.other_channels:
        out.append(
            "frames on other channels, counted and not fed: "
            + ", ".join(f"{k} x{v}" for k, v in sorted(report.other_channels.items()))
        )
    if report.rejected:
        out.append(
            "frames the controller rejected: " + ", ".join(f"{k} {v}" for k, v in sorted(report.rejected.items()))
        )
    for f in report.faults:
        out.append(f"controller fault during replay: {f.reason} at tick {f.tick}: {f.detail}")
    if report.checks:
        exact = [f"{k} {a}{' = ' if a == b else ' != '}{b}" for k, a, b in report.checks if k in EXACT_CHECKS]
        approx = [f"{k} {a} ~ {b}" for k, a, b in report.checks if k not in EXACT_CHECKS]
        out.append(
            "metrics.json against the replay: "
            + ", ".join(exact)
            + ("; from time stamps: " + ", ".join(approx) if approx else "")
        )
    for note in report.notes:
        out.append(f"note: {note}")
    for line in report.assumed:
        out.append(f"assumed: {line}")
    return "\n".join(out)


def _frame_json(report: ReplayReport, msg: Any, line: int | None = None) -> dict[str, Any]:
    out: dict[str, Any] = {
        "frame": frame_text(msg),
        "message": message_name(msg),
        "signals": decode_signals(msg, report.profile),
    }
    if line is not None:
        out["line"] = line
        out["timestamp"] = msg.timestamp
    return out


def report_json(report: ReplayReport) -> dict[str, Any]:
    """The report as a JSON-able document (``canrig replay --json``)."""
    divs = []
    for d in report.divergences:
        tick = d.expected_tick if d.expected_tick is not None else d.tick
        divs.append(
            {
                "kind": d.kind,
                "aspect": d.aspect,
                "difference": difference_text(d, report.profile),
                "tick": tick,
                "t_s": report.time_of(tick),
                "controller_tick": d.tick,
                "message": message_name(d.expected.msg if d.expected is not None else d.produced),  # type: ignore[arg-type]  # one of the two is set
                "expected": None if d.expected is None else _frame_json(report, d.expected.msg, d.expected.line),
                "produced": None if d.produced is None else _frame_json(report, d.produced),
                "count": d.count,
            }
        )
    return {
        "trace": str(report.trace),
        "config": str(report.config),
        "plant": report.plant,
        "law": report.law,
        "rate_hz": report.rate_hz,
        "result": report.result,
        "ambiguous_at": report.ambiguous_at,
        "ambiguous_untried": report.ambiguous_untried,
        "exit_code": report.exit_code,
        "frames_in_trace": report.frames_in_trace,
        "ticks_in_trace": report.ticks_in_trace,
        "controller_frames_in_trace": report.controller_frames_in_trace,
        "inputs_in_trace": report.inputs_in_trace,
        "ticks_compared": report.ticks_compared,
        "frames_compared": report.frames_compared,
        "frames_identical": report.frames_identical,
        "inputs_fed": report.inputs_fed,
        "mode": report.mode,
        "unknown_ids": dict(sorted(report.unknown_ids.items())),
        "other_channels": dict(sorted(report.other_channels.items())),
        "assumed": report.assumed,
        "checks": [{"name": k, "recorded": a, "replayed": b} for k, a, b in report.checks],
        "rejected": dict(sorted(report.rejected.items())),
        "faults": [f.to_json() for f in report.faults],
        "notes": report.notes,
        "divergences": divs,
    }


#: The checks that follow from what the trace holds: equal whenever the replay is identical.
EXACT_CHECKS = frozenset(("ticks", "skipped_ticks", "missed_feedback", "held_ticks", "deadline_misses"))


def cross_check(recorded: dict[str, Any] | None, result: Any, loop: Any) -> list[tuple[str, Any, Any]]:
    """The recorded real-time run's counts (metrics.json) against the replayed loop's.

    ``skipped_ticks``, ``missed_feedback``, ``held_ticks``, ``deadline_misses`` and ``ticks`` are
    decided by what the trace holds and must agree; ``late_starts`` is decided on a time chosen in a
    window of the trace and may count fewer; ``late_commands_sent`` is counted from the commands'
    time stamps (the loop counts on a clock read just after them) and may count fewer.
    """
    if recorded is None:
        return []
    stats = recorded.get("loop") or {}
    replayed_loop = result.loop or {}
    pairs = [
        ("ticks", recorded.get("ticks"), result.ticks),
        ("skipped_ticks", stats.get("skipped_ticks"), replayed_loop.get("skipped_ticks")),
        ("missed_feedback", stats.get("missed_feedback"), replayed_loop.get("missed_feedback")),
        ("held_ticks", recorded.get("held_ticks"), result.held_ticks),
        ("deadline_misses", recorded.get("deadline_misses"), result.deadline_misses),
        ("late_starts", stats.get("late_starts"), getattr(getattr(loop, "scheduler", None), "late_starts", None)),
        ("late_commands_sent", stats.get("late_commands_sent"), getattr(loop, "late_commands_in_trace", None)),
    ]
    return [(k, a, b) for k, a, b in pairs if a is not None and b is not None]
