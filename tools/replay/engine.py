"""``replay_trace``: rebuild the controller from a configuration and run it against a trace.

The controller is built exactly as ``canrig run`` builds it (:func:`tools.runconfig.resolve`,
:func:`firmware_py.config.build_app`) and runs in the real :class:`~firmware_py.loop.LockstepLoop`
(NMT start, enable sequence, ticks, shut-down) on a :class:`~tools.replay.bus.ReplayBus`, with a
:class:`~tools.replay.bus.VirtualClock` as its watchdog clock. Nothing of the firmware is
stubbed: what is compared is every frame it puts on the bus.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from firmware_py.config import build_app
from firmware_py.loop import LockstepLoop
from tools.recorder import digest_frames
from tools.replay.bus import STOP_TAG, ReplayBus, VirtualClock
from tools.replay.frames import is_controller_frame, message_name, sync_id
from tools.replay.reader import TraceFrame, read_trace
from tools.replay.report import ReplayReport
from tools.runconfig import resolve

__all__ = ["ReplaySetupError", "replay_trace", "find_config"]


class ReplaySetupError(ValueError):
    """The replay cannot start (no configuration found)."""


def find_config(trace: Path, config: Path | None) -> Path:
    """*config*, else the ``config.toml`` beside *trace*.

    :raises ReplaySetupError: if there is none.
    """
    if config is not None:
        return config
    beside = trace.parent / "config.toml"
    if not beside.is_file():
        raise ReplaySetupError(f"{trace}: no config.toml beside the trace (in {trace.parent or '.'}); "
                               f"pass --config FILE (the run's config.toml)")
    return beside


def _recorded_metrics(trace: Path, notes: list[str]) -> dict[str, Any] | None:
    """The ``metrics.json`` of the run that wrote *trace*, if it lies beside it and names it."""
    path = trace.parent / "metrics.json"
    if not path.is_file():
        return None
    try:
        m = json.loads(path.read_text(encoding="utf-8"))
        if Path(str(m["trace"]["file"])).name != trace.name:
            return None
    except (ValueError, KeyError, TypeError, OSError):
        notes.append(f"{path} is not a canrig metrics.json: ignored")
        return None
    return m


def _interrupted_at(frames: list[TraceFrame]) -> int | None:
    """First controlword after the last SYNC: where the shut-down of an interrupted run began."""
    sid = sync_id()
    last_sync = max((i for i, f in enumerate(frames) if is_controller_frame(f.msg) and f.msg.arbitration_id == sid),
                    default=None)
    if last_sync is None:
        return None
    for i in range(last_sync + 1, len(frames)):
        msg = frames[i].msg
        if is_controller_frame(msg) and message_name(msg).startswith("CONTROLWORD_"):
            return i
    return None


def replay_trace(trace: str | Path, config: str | Path | None = None, *,
                 all_divergences: bool = False) -> ReplayReport:
    """Replay *trace* into the controller configured by *config* (default: ``config.toml`` beside it).

    :param all_divergences: record every divergence instead of stopping at the first.
    :raises tools.replay.reader.TraceError: the trace cannot be read (file, line, what).
    :raises ReplaySetupError: no configuration found.
    :raises dbc.configfile.ConfigError: the configuration is invalid.
    """
    trace = Path(trace)
    frames = read_trace(trace)
    cfg = find_config(trace, Path(config) if config is not None else None)
    resolved = resolve(cfg)
    notes: list[str] = []
    recorded = _recorded_metrics(trace, notes)
    interrupted_at = None
    complete = False
    if recorded is not None:
        complete = recorded.get("trace", {}).get("frames") == len(frames)
        if not complete:
            notes.append(f"{trace.parent / 'metrics.json'} counts {recorded.get('trace', {}).get('frames')} frames, "
                         f"the trace holds {len(frames)}: it is not the whole recorded run")
        if recorded.get("trace_digest") and digest_frames(f.msg for f in frames) != recorded["trace_digest"]:
            notes.append(f"the trace's digest differs from trace_digest in {trace.parent / 'metrics.json'}: "
                         "the file was changed after it was recorded")
        if recorded.get("interrupted"):
            interrupted_at = _interrupted_at(frames)
    clock = VirtualClock()
    bus = ReplayBus(frames, clock=clock, stop_at_first=not all_divergences, interrupted_at=interrupted_at,
                    complete=complete)
    app = build_app(resolved.controller)
    loop = LockstepLoop(bus, app, rate_hz=resolved.run.rate_hz, ticks=bus.trace_ticks,
                        params=resolved.controller.controller, clock=clock)
    try:
        result = loop.run()
    finally:
        bus.shutdown()
    bus.finish()
    if bus.trace_ticks != resolved.run.ticks:
        notes.append(f"the trace holds {bus.trace_ticks} ticks, the configuration plans {resolved.run.ticks}: "
                     f"the replay ran the trace's {bus.trace_ticks}")
    if bus.interrupt_emulated:
        notes.append(f"the recorded run was interrupted (Ctrl-C) during tick {bus.tick} (metrics.json): the replay "
                     "interrupted the controller at the same frame and compared its shut-down")
    elif recorded is not None and recorded.get("interrupted"):
        notes.append(f"the recorded run was interrupted (Ctrl-C) after tick {bus.tick}, between two ticks "
                     "(metrics.json): the replay ran to the same tick and compared its shut-down")
    if bus.ended_at_tick is not None:
        notes.append(f"the trace ends during tick {bus.ended_at_tick}, before the controller was done (a trace cut "
                     "short?): what the controller did after its end was not compared")
    if bus.pending_inputs() and not bus.stopped:
        notes.append(f"{bus.pending_inputs()} recorded inputs were never fed: the controller stopped before them")
    faults = [f for f in result.faults if STOP_TAG not in str(f.get("detail", ""))]
    return ReplayReport(
        trace=trace, config=cfg, plant=resolved.run.plant, law=resolved.run.law, rate_hz=resolved.run.rate_hz,
        frames_in_trace=len(frames), ticks_in_trace=bus.trace_ticks,
        controller_frames_in_trace=bus.expected_total, inputs_in_trace=bus.inputs_total,
        ticks_compared=bus.ticks_compared, frames_compared=bus.frames_compared,
        frames_identical=bus.frames_identical, inputs_fed=bus.inputs_fed, divergences=bus.divergences,
        unknown_ids=bus.unknown_ids, rejected=dict(result.frames_rejected), faults=faults, notes=notes,
        interrupted=result.interrupted and not bus.interrupt_emulated, all_divergences=all_divergences,
    )
