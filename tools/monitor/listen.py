"""The monitor's I/O: a listen-only bus connection, the optional trace file, when to stop.

:class:`ListenOnly` wraps the python-can bus and offers ``recv`` and ``shutdown`` only, so nothing
in the monitor can send a frame. Every received frame goes to the state first, then to the trace
(:class:`~canrig.tools.trace.recorder.TraceRecorder`: the file's suffix picks python-can's writer, as
``canrig run --trace``; frames are marked ``R``, stamped with wall time since the monitor
started). Ctrl-C takes effect between two frames (:class:`~canrig.tools.run.interrupts.InterruptGuard`),
so the trace file ends with the last frame received, complete.

It stops after *duration_s*, when the bus has been quiet for *idle_exit_s* after the first frame,
or on Ctrl-C (exit 130).
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import can

from canrig.tools.monitor.state import MonitorState
from canrig.tools.monitor.views import event_line, rich_view, status_line, summary_lines
from canrig.tools.run.interrupts import InterruptGuard
from canrig.tools.trace.recorder import TraceRecorder

__all__ = ["VIEWS", "ListenOnly", "MonitorOptions", "run_monitor"]

#: ``auto``: the live plot where a display exists, else the terminal view.
VIEWS = ("auto", "plot", "terminal", "plain")


class ListenOnly:
    """A python-can bus that can only receive (the monitor never sends a frame).

    :param bus: the connection.
    """

    def __init__(self, bus: can.BusABC) -> None:
        self._bus = bus
        self.channel_info = getattr(bus, "channel_info", "")

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """The next frame, or ``None`` after *timeout* seconds."""
        return self._bus.recv(timeout)

    def shutdown(self) -> None:
        """Close the connection."""
        self._bus.shutdown()


@dataclass(frozen=True)
class MonitorOptions:
    """How to monitor."""

    view: str = "auto"
    record: Path | None = None
    duration_s: float | None = None
    #: Stop when no frame arrived for this long after the first one (s); ``None``: never.
    idle_exit_s: float | None = None
    rate_hz: float | None = None
    counts_per_rev: tuple[int, int] = (400_000, 65_536)
    #: Period of the plain view's status line and the terminal view's refresh (s).
    every_s: float = 1.0


class _Plain:
    def __init__(self, out: TextIO, every_s: float) -> None:
        self.out, self.every_s = out, every_s
        self._shown = -1

    def start(self, state: MonitorState) -> None:
        pass

    def event(self, state: MonitorState, line: str) -> None:
        print(line, file=self.out, flush=True)

    def update(self, state: MonitorState) -> None:
        if state.frames != self._shown:  # nothing new: no repeated line
            print(status_line(state), file=self.out, flush=True)
            self._shown = state.frames

    def stop(self, state: MonitorState) -> None:
        pass


class _Terminal:
    """rich's Live display; on a non-terminal it prints the last view when it stops."""

    def __init__(self, out: TextIO, every_s: float) -> None:
        from rich.console import Console

        self.console = Console(file=out)
        self.every_s = every_s
        self.live: Any = None

    def start(self, state: MonitorState) -> None:
        from rich.live import Live

        self.live = Live(rich_view(state), console=self.console, auto_refresh=False, transient=False)
        self.live.start()

    def event(self, state: MonitorState, line: str) -> None:
        if not self.console.is_terminal:
            self.console.print(line, markup=False, highlight=False)

    def update(self, state: MonitorState) -> None:
        self.live.update(rich_view(state), refresh=True)

    def stop(self, state: MonitorState) -> None:
        if self.live is not None:
            self.live.update(rich_view(state), refresh=True)
            self.live.stop()
            if not self.console.is_terminal:
                self.console.line()


def _listen(
    bus: ListenOnly,
    state: MonitorState,
    opts: MonitorOptions,
    recorder: TraceRecorder | None,
    view: Any,
    checkpoint: Callable[[], None],
    stop: threading.Event,
    lock: threading.Lock | None,
    clock: Callable[[], float],
) -> str:
    """Receive until a stop condition; returns why it stopped."""
    t_start = clock()
    last_frame: float | None = None
    next_view = t_start
    seen_events = 0
    while not stop.is_set():
        msg = bus.recv(0.05)
        now = clock()
        if msg is not None:
            last_frame = now
            if lock is not None:
                with lock:
                    state.feed(msg)
            else:
                state.feed(msg)
            if recorder is not None:
                recorder.on_frame(msg, False)
        if view is not None:
            while seen_events < len(state.events):
                view.event(state, event_line(state.events[seen_events], state.first_t))
                seen_events += 1
            if now >= next_view:
                view.update(state)
                next_view = now + opts.every_s
        checkpoint()
        if opts.duration_s is not None and now - t_start >= opts.duration_s:
            return "duration"
        if opts.idle_exit_s is not None and last_frame is not None and now - last_frame >= opts.idle_exit_s:
            return "bus quiet"
    return "stopped"


def run_monitor(
    bus: can.BusABC,
    opts: MonitorOptions,
    *,
    out: TextIO | None = None,
    stop: threading.Event | None = None,
    clock: Callable[[], float] = time.monotonic,
) -> tuple[int, MonitorState]:
    """Monitor *bus* until a stop condition; returns the exit status (0, or 130 on Ctrl-C) and the
    state. *bus* is shut down at the end.

    :param stop: set it to stop from another thread (``canrig run --monitor`` in-process).
    """
    out = out if out is not None else sys.stdout
    listen = ListenOnly(bus)
    state = MonitorState(rate_hz=opts.rate_hz, counts_per_rev=opts.counts_per_rev)
    stop = stop if stop is not None else threading.Event()
    recorder = TraceRecorder(opts.record) if opts.record is not None else None
    view_name = opts.view
    if view_name == "auto":
        from canrig.tools.monitor.liveplot import display_available

        view_name = (
            "plot" if display_available() and threading.current_thread() is threading.main_thread() else "terminal"
        )
    code = 0
    why = ""
    try:
        with InterruptGuard() as guard:
            try:
                if view_name == "plot":
                    why = _plot(listen, state, opts, recorder, stop, clock, guard.checkpoint)
                else:
                    view: Any = _Plain(out, opts.every_s) if view_name == "plain" else _Terminal(out, opts.every_s)
                    view.start(state)
                    try:
                        why = _listen(listen, state, opts, recorder, view, guard.checkpoint, stop, None, clock)
                    finally:
                        view.stop(state)
            except KeyboardInterrupt:
                why, code = "interrupted", 130
            finally:
                guard.hold()
                if recorder is not None:
                    recorder.close()
                listen.shutdown()
                rec = (
                    None
                    if recorder is None
                    else f"{recorder.path} ({recorder.frames} frames, digest {recorder.trace_digest[:16]})"
                )
                print(f"monitor stopped: {why}", file=out)
                for line in summary_lines(state, rec):
                    print(line, file=out, flush=True)
    except KeyboardInterrupt:
        code = 130
    return code, state


def _plot(
    bus: ListenOnly,
    state: MonitorState,
    opts: MonitorOptions,
    recorder: TraceRecorder | None,
    stop: threading.Event,
    clock: Callable[[], float],
    checkpoint: Callable[[], None],
) -> str:
    """The live plot in this (main) thread, the receiving loop in another."""
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    from canrig.tools.monitor.liveplot import draw, make_figure

    lock = threading.Lock()
    result: list[str] = []

    def worker() -> None:
        result.append(_listen(bus, state, opts, recorder, None, lambda: None, stop, lock, clock))

    thread = threading.Thread(target=worker, name="monitor-recv", daemon=True)
    fig, art = make_figure()

    def frame(_i: int) -> list[Any]:
        draw(state, art, lock)
        if not thread.is_alive():
            plt.close(fig)
        checkpoint()
        return []

    anim = FuncAnimation(fig, frame, interval=max(int(1000 * min(opts.every_s, 0.2)), 50), cache_frame_data=False)
    thread.start()
    try:
        plt.show()
    finally:
        stop.set()
        thread.join(5.0)
        del anim
    return result[0] if result else "window closed"
