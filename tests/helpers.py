"""Small helpers for tests that start processes."""

from __future__ import annotations

import signal


def sigint_default() -> None:
    """``preexec_fn`` for a child that must see Ctrl-C: a shell that started the test run in the
    background ignores SIGINT, the child would inherit that and never raise KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
