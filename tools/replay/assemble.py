"""From a replay to its report: :class:`Attempt` (what one replay of a trace produced) and
:func:`assemble`, which turns the best attempt into a :class:`~canrig.tools.replay.report.ReplayReport`
with, in words, what the replay assumed about the trace and what it noticed (the report's text;
:mod:`canrig.tools.replay.report` formats it)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from canrig.firmware_py.loop import ControlLoop
from canrig.firmware_py.result import LoopResult
from canrig.tools.replay.bus import ReplayBus, ReplayStopped
from canrig.tools.replay.report import ReplayReport, cross_check
from canrig.tools.replay.timeline import Normalized
from canrig.tools.replay.view import TraceView
from canrig.tools.run.config import Resolved
from canrig.tools.trace.reader import TraceFrame

__all__ = ["Attempt", "assemble"]


@dataclass
class Attempt:
    """One replay of a trace: the bus it ran on, the loop, its result, the trace's reading."""

    bus: ReplayBus
    loop: ControlLoop
    result: LoopResult
    view: TraceView
    normalized: Normalized | None
    aborted: bool = False

    @property
    def first_tick(self) -> int | None:
        """Tick of the first divergence (``None``: identical)."""
        if not self.bus.divergences:
            return None
        d = self.bus.divergences[0]
        return d.expected_tick if d.expected_tick is not None else d.tick


def assemble(
    trace: Path,
    cfg: Path,
    resolved: Resolved,
    recorded: dict[str, Any] | None,
    frames: list[TraceFrame],
    att: Attempt,
    overrides: dict[int, bool],
    tries: int,
    notes: list[str],
    all_divergences: bool,
) -> ReplayReport:
    """The report of the replay *att* of *trace*: counts, divergences, and in words what the replay
    assumed about the trace and what it noticed (*notes* so far: the reading of the trace)."""
    bus, view, result, run = att.bus, att.view, att.result, resolved.run
    realtime = run.mode == "realtime"
    assumed = list(view.assumed)
    planned = run.ticks
    last = view.ticks[-1].k + 1 if view.ticks else 0
    if realtime:
        skipped = last - len(view.ticks)
        assumed.append(
            f"real time (the configuration's mode): {len(view.ticks)} ticks recorded of {last}, numbered by their "
            f"SYNC counters ({skipped} skipped); overrun policy {resolved.controller.realtime.overrun}, late "
            f"tolerance {resolved.controller.realtime.late_tolerance:g} periods (the configuration's)"
        )
        if att.normalized is not None:
            assumed.append(
                f"the trace's clock strays up to {1e3 * att.normalized.clock_spread_s:.3f} ms from the controller's "
                "deadlines (its latest SYNC): the recorded overrun decisions are checked to that precision"
            )
    if att.normalized is not None:
        n = att.normalized
        assumed.append(
            "feedback logged before its tick's command was on time unless the trace shows otherwise; "
            f"ticks judged late (held): {len(n.held)}, undecidable from the time stamps: {len(n.ambiguous)}"
        )
    if tries:
        flips = ", ".join(f"tick {k}: {'held' if v else 'fresh'}" for k, v in sorted(overrides.items()))
        assumed.append(
            f"{tries} more replays tried the other reading of ambiguous ticks"
            + (f"; kept {flips}" if flips else "; none replayed further")
        )
    if not realtime and last != planned:
        notes.append(
            f"the trace holds {last} ticks, the configuration plans {planned}: the replay ran the trace's {last}"
        )
    stopped_early = bus.interrupt_emulated or bus.ended_at_tick is not None or bus.divergences
    if realtime and recorded is None and last < planned and not stopped_early and not result.faults:
        notes.append(
            f"the recorded run ended after tick {last - 1}, the configuration plans {planned} ticks "
            "(its last ticks skipped, or is --config not the run's?)"
        )
    sched = getattr(att.loop, "scheduler", None)
    for k in getattr(sched, "unmatched", []):
        notes.append(
            f"after tick {k} the configuration's overrun policy could not have decided as the recorded run did "
            "(a change of policy, tolerance or rate?)"
        )
    where = "during the start-up (before tick 0)" if bus.tick < 0 else f"during tick {bus.tick}"
    if bus.interrupt_emulated:
        known = "metrics.json says so" if recorded is not None else "assumed: it stopped before its planned end"
        notes.append(
            f"the recorded run was interrupted (Ctrl-C) {where} ({known}): the replay interrupted the "
            "controller at the same frame and compared its shut-down"
        )
    elif recorded is not None and recorded.get("interrupted"):
        notes.append(
            f"the recorded run was interrupted (Ctrl-C) after tick {bus.tick}, between two ticks "
            "(metrics.json): the replay ran to the same tick and compared its shut-down"
        )
    if att.aborted:
        notes.append(
            f"the recorded run stopped after tick {bus.tick} on a fault from outside the controller "
            "(metrics.json): the replay raised it at the same point and compared the safe stop"
        )
    if bus.ended_at_tick is not None:
        notes.append(
            f"the trace ends during tick {bus.ended_at_tick}, before the controller was done (a trace cut "
            "short?): what the controller did after its end was not compared"
        )
    if bus.pending_inputs() and not bus.stopped:
        notes.append(f"{bus.pending_inputs()} recorded inputs were never fed: the controller stopped before them")
    faults = [f for f in result.faults if not (f.cause is not None and issubclass(f.cause, ReplayStopped))]
    return ReplayReport(
        trace=trace,
        config=cfg,
        plant=run.plant,
        law=run.law,
        mode=run.mode,
        profile=run.profile,
        rate_hz=run.rate_hz,
        frames_in_trace=len(frames),
        ticks_in_trace=len(view.ticks),
        controller_frames_in_trace=bus.expected_total,
        inputs_in_trace=bus.inputs_total,
        ticks_compared=bus.ticks_compared,
        frames_compared=bus.frames_compared,
        frames_identical=bus.frames_identical,
        inputs_fed=bus.inputs_fed,
        divergences=bus.divergences,
        unknown_ids=view.unknown_ids,
        other_channels=view.other_channels,
        rejected=dict(result.frames_rejected),
        faults=faults,
        notes=notes,
        assumed=assumed,
        checks=cross_check(recorded, result, att.loop) if realtime and not bus.divergences else [],
        interrupted=result.interrupted and not bus.interrupt_emulated,
        all_divergences=all_divergences,
        ticks_before_first=sum(1 for t in view.ticks if att.first_tick is not None and t.k < att.first_tick),
        clock_spread_s=None if att.normalized is None else att.normalized.clock_spread_s,
    )
