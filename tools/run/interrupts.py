"""Ctrl-C during a run: stop at a safe point, never in the middle of a frame.

Python turns SIGINT into a :class:`KeyboardInterrupt` wherever the main thread happens to be. In
a run that could be between receiving a frame and writing it to the trace, or between sending a
frame and counting it, and the counts would no longer reconcile. :class:`InterruptGuard` holds
SIGINT instead and delivers it as :class:`KeyboardInterrupt` at :meth:`~InterruptGuard.checkpoint`,
which the run calls where nothing is half done (the loop's idle callback, after the rig and the
recorder have handled every queued frame). The controller loop catches it and shuts the drives
down; the trace is then flushed and the run folder written with further SIGINTs held, and the
interrupt is raised when the guard exits if no checkpoint delivered it, so the command still ends
with status 130.

The guard is fail-safe: until the first :meth:`~InterruptGuard.checkpoint` call (code that has no
checkpoints) SIGINT is raised at once, as without the guard; and until :meth:`~InterruptGuard.hold`
is called, a second SIGINT before the first was delivered (a stuck run) is raised at once. Outside
the main thread the guard does nothing (signals go to the main thread).
"""

from __future__ import annotations

import signal
import threading
from types import FrameType, TracebackType

__all__ = ["InterruptGuard"]


class InterruptGuard:
    """Context manager: hold SIGINT, deliver it at :meth:`checkpoint`, re-raise it on exit."""

    def __init__(self) -> None:
        #: SIGINTs received while the guard was installed.
        self.received = 0
        self._pending = False
        self._delivered = False
        self._previous: object = None
        self._installed = False
        self._holding = False
        self._armed = False

    @property
    def interrupted(self) -> bool:
        """A SIGINT arrived while the guard was installed."""
        return self.received > 0

    def _handler(self, signum: int, frame: FrameType | None) -> None:
        self.received += 1
        if not self._holding and not self._delivered and (self._pending or not self._armed):
            self._pending = False
            self._delivered = True
            raise KeyboardInterrupt
        self._pending = True

    def __enter__(self) -> InterruptGuard:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handler)
            self._installed = True
        return self

    def arm(self) -> None:
        """From now on SIGINT waits for the next :meth:`checkpoint` (code that has checkpoints soon:
        a run arms it before it starts its children, so a Ctrl-C during their start-up is delivered
        at the controller's first safe point instead of wherever Python happens to be)."""
        self._armed = True

    def checkpoint(self) -> None:
        """Raise :class:`KeyboardInterrupt` here if a SIGINT is waiting (once per guard). The first
        call arms the guard: from then on SIGINT waits for a checkpoint."""
        self._armed = True
        if self._pending and not self._delivered:
            self._pending = False
            self._delivered = True
            raise KeyboardInterrupt

    def hold(self) -> None:
        """From now on only count SIGINTs (while the trace is flushed and the run folder written);
        one that was never delivered is raised when the guard exits."""
        self._holding = True

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._installed:
            signal.signal(signal.SIGINT, self._previous)  # type: ignore[arg-type]  # saved by signal.getsignal
            self._installed = False
        if exc_type is None and self._pending and not self._delivered:
            self._pending = False
            self._delivered = True
            raise KeyboardInterrupt
