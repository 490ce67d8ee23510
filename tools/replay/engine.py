"""``replay_trace``: rebuild the controller from a configuration and run it against a trace.

The controller is built exactly as ``canrig run`` builds it (:func:`canrig.tools.run.config.resolve`,
:func:`canrig.firmware_py.config.build_app`) and runs in the real loop of the recorded run's mode —
:class:`~canrig.firmware_py.loop.LockstepLoop`, or for a real-time run
:class:`~canrig.tools.replay.clock.ReplayRealtimeLoop` (the real-time loop on a scheduler fed from
the trace) — on a :class:`~canrig.tools.replay.bus.ReplayBus`, with a
:class:`~canrig.tools.replay.clock.VirtualClock` as its clock. Nothing of the firmware is stubbed:
what is compared is every frame it puts on the bus.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from canrig.dbc.profiles import profile_codec
from canrig.firmware_py.config import build_app
from canrig.firmware_py.loop import ControlLoop, LockstepLoop
from canrig.runtime.errors import CanrigError
from canrig.tools.replay.assemble import Attempt, assemble
from canrig.tools.replay.bus import ReplayBus
from canrig.tools.replay.clock import ReplayRealtimeLoop, VirtualClock
from canrig.tools.replay.order import bus_order
from canrig.tools.replay.report import ReplayReport
from canrig.tools.replay.timeline import Normalized, Timeline, normalize, spread
from canrig.tools.replay.view import TraceView, attribute
from canrig.tools.run.config import Resolved, resolve
from canrig.tools.trace.reader import TraceFrame, read_trace
from canrig.tools.trace.recorder import digest_frames

__all__ = ["ReplaySetupError", "find_config", "replay_trace"]

#: Replays more, at most, to settle ticks whose held-or-fresh decision the time stamps of another
#: node's trace could not (each one tries the other reading of one such tick).
MAX_RETRIES = 32


class ReplaySetupError(CanrigError, ValueError):
    """The replay cannot start (no configuration found)."""

    exit_code = 2


def find_config(trace: Path, config: Path | None) -> Path:
    """*config*, else ``STEM.toml`` beside *trace* (``ext.log`` -> ``ext.toml``), else the
    ``config.toml`` beside it.

    :raises ReplaySetupError: if there is none.
    """
    if config is not None:
        return config
    stem = trace.name.split(".")[0]
    for beside in (trace.parent / f"{stem}.toml", trace.parent / "config.toml"):
        if beside.is_file():
            return beside
    raise ReplaySetupError(
        f"{trace}: no config.toml beside the trace (in {trace.parent or '.'}); "
        "pass --config FILE (the run's config.toml)"
    )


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
    return m if isinstance(m, dict) else None


def _external_stop(recorded: dict[str, Any] | None, view: TraceView) -> str | None:
    """The recorded run's fault that came from outside the controller, if it stopped on one: a
    ``drive_fault`` after its last tick's commands (between ticks the loop checks only its child
    processes: one had died). Replay reports it through the loop's own check, at the same tick."""
    if recorded is None or not view.ending.fault_after_tick:
        return None
    faults = recorded.get("faults") or []
    if faults and faults[0].get("reason") == "drive_fault":
        return str(faults[0].get("detail", "drive fault"))
    return None


def _slack(resolved: Resolved, view: TraceView) -> float:
    """How far a recorded decision time may be off: a few us of rounding in the controller's own
    trace; in another node's, how late it stamped a SYNC (its clock is not the controller's)."""
    if view.source == "controller":
        return 5e-6
    return max(50e-6, 0.1 * resolved.run.period_s, spread(view.ticks, resolved.run.period_s))


def _attempt(
    frames: list[TraceFrame],
    resolved: Resolved,
    recorded: dict[str, Any] | None,
    *,
    all_divergences: bool,
    complete: bool,
    overrides: dict[int, bool],
    progress: Callable[[int, int], None] | None = None,
) -> Attempt:
    run = resolved.run
    realtime = run.mode == "realtime"
    app = build_app(resolved.controller)
    codec = profile_codec(run.profile)
    view = attribute(frames, realtime=realtime, period_s=run.period_s, metrics=recorded, codec=codec)
    rt = resolved.controller.realtime
    timeout = None if realtime else resolved.controller.controller.response_timeout_s
    own = view.source == "controller"
    normalized: Normalized | None = normalize(
        view, app.node_ids, run.period_s, rt.late_tolerance, rt.overrun, overrides, lockstep_timeout_s=timeout, own=own
    )
    if normalized is not None and normalized.held:
        assumed = view.assumed
        view = attribute(normalized.frames, realtime=realtime, period_s=run.period_s, metrics=recorded, codec=codec)
        view.assumed = assumed
        if own:
            view.assumed.append(
                "the trace was recorded before the safe stop went out at once: the feedback recorded before "
                "it came after the decision to stop, and is fed after it"
            )
    if own:
        normalized = None
    ending = view.ending
    if recorded is not None:
        interrupt = bool(recorded.get("interrupted"))
    else:
        last = view.ticks[-1].k + 1 if view.ticks else 0
        interrupt = ending.shutdown_at is not None and not ending.faulted and last < run.ticks
    external = _external_stop(recorded, view)
    clock = VirtualClock()
    bus = ReplayBus(view, clock=clock, stop_at_first=not all_divergences, complete=complete, interrupt=interrupt)
    aborted: list[str] = []

    # polled between ticks as often as in the run: each loop's own progress_every (250 ticks in
    # lockstep; a quarter second of run time in real time, canrig.firmware_py.realtime)
    def should_abort() -> str | None:
        if external is not None and not aborted and bus.at(view.ending.fault_at):
            aborted.append(external)
            return external
        return None

    common: dict[str, Any] = dict(
        params=resolved.controller.controller,
        bringup=resolved.controller.bringup,
        boot=view.boot,
        clock=clock,
        progress=progress,
        should_abort=should_abort if external is not None else None,
    )
    loop: ControlLoop
    if realtime:
        ticks = view.ticks[-1].k + 1 if view.ticks else 0
        loop = ReplayRealtimeLoop(
            bus,
            app,
            rate_hz=run.rate_hz,
            ticks=ticks,
            realtime=resolved.controller.realtime,
            timeline=Timeline(view, run.period_s, external_stop=external is not None),
            slack_s=_slack(resolved, view),
            **common,
        )
    else:
        loop = LockstepLoop(bus, app, rate_hz=run.rate_hz, ticks=len(view.ticks), **common)
    try:
        result = loop.run()
    finally:
        bus.shutdown()
    bus.finish()
    return Attempt(bus, loop, result, view, normalized, bool(aborted))


def _search(first: Attempt, run_with: Any) -> tuple[Attempt, dict[int, bool], int, list[int]]:
    """Try the other reading of ambiguous ticks before the first divergence (latest first), while
    that moves the divergence later or removes it. Returns the best attempt, its overrides, the
    number of replays tried, and the ambiguous ticks before the best attempt's divergence whose other
    reading was never tried (the budget of :data:`MAX_RETRIES` ran out: the trace cannot decide)."""
    best, tries = first, 0
    overrides: dict[int, bool] = {}
    tried: set[frozenset[tuple[int, bool]]] = set()

    def open_ticks() -> list[int]:
        if best.first_tick is None or best.normalized is None:
            return []
        return [k for k in best.normalized.ambiguous if k <= best.first_tick and k not in overrides]

    while best.first_tick is not None and best.normalized is not None and tries < MAX_RETRIES:
        held = set(best.normalized.held)
        improved = False
        for k in reversed(open_ticks()):
            if tries >= MAX_RETRIES:
                break
            tries += 1
            trial = {**overrides, k: k not in held}
            tried.add(frozenset(trial.items()))
            got = run_with(trial)
            if got.first_tick is None or got.first_tick > best.first_tick:
                best, overrides, improved = got, trial, True
                break
        if not improved:
            break
    held_now = set(best.normalized.held) if best.normalized is not None else set()
    untried = [k for k in open_ticks() if frozenset({**overrides, k: k not in held_now}.items()) not in tried]
    return best, overrides, tries, untried


def replay_trace(
    trace: str | Path,
    config: str | Path | None = None,
    *,
    all_divergences: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> ReplayReport:
    """Replay *trace* into the controller configured by *config* (default: ``config.toml`` beside it).

    :param all_divergences: record every divergence instead of stopping at the first.
    :param progress: called as ``progress(tick, ticks)`` as often as in the run: every 250 ticks of a
        lockstep replay, every quarter second of run time of a real-time one.
    :raises canrig.tools.trace.reader.TraceError: the trace cannot be read (file, line, what).
    :raises ReplaySetupError: no configuration found.
    :raises canrig.runtime.configfile.ConfigError: the configuration is invalid.
    """
    trace = Path(trace)
    notes: list[str] = []
    recorded = _recorded_metrics(trace, notes)
    # a run interrupted before the controller's first frame records an empty trace, and says so
    empty_ok = recorded is not None and recorded.get("interrupted") and recorded.get("trace", {}).get("frames") == 0
    frames, order_note = bus_order(read_trace(trace, allow_empty=bool(empty_ok)))
    if order_note:
        notes.insert(0, order_note)
    cfg = find_config(trace, Path(config) if config is not None else None)
    resolved = resolve(cfg)
    complete = False
    if recorded is not None:
        complete = recorded.get("trace", {}).get("frames") == len(frames)
        if not complete:
            notes.append(
                f"{trace.parent / 'metrics.json'} counts {recorded.get('trace', {}).get('frames')} frames, "
                f"the trace holds {len(frames)}: it is not the whole recorded run"
            )
        if recorded.get("trace_digest") and digest_frames(f.msg for f in frames) != recorded["trace_digest"]:
            notes.append(
                f"the trace's digest differs from trace_digest in {trace.parent / 'metrics.json'}: "
                "the file was changed after it was recorded"
            )

    def run_with(overrides: dict[int, bool]) -> Attempt:
        return _attempt(
            frames,
            resolved,
            recorded,
            all_divergences=all_divergences,
            complete=complete,
            overrides=overrides,
            progress=progress,
        )

    first = run_with({})
    best, overrides, tries, untried = _search(first, run_with) if not all_divergences else (first, {}, 0, [])
    report = assemble(trace, cfg, resolved, recorded, frames, best, overrides, tries, notes, all_divergences)
    if untried and report.divergences:
        report.ambiguous_at = untried[-1]
        report.ambiguous_untried = untried
    return report
