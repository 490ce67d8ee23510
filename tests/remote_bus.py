"""A python-can-remote server on 127.0.0.1 for a test, and stopping child processes by PID."""

from __future__ import annotations

import contextlib
import signal
import subprocess
import sys
from collections.abc import Iterator

from helpers import sigint_default


def stop(proc: subprocess.Popen, sig: int = signal.SIGINT, timeout_s: float = 15.0) -> None:
    """Signal *proc* (by its PID) and wait; kill it if it does not end."""
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@contextlib.contextmanager
def remote_server(sched_fifo: int = 0) -> Iterator[str]:
    """``python -m canrig.tools.bus.server`` on a free port; yields its ``ws://127.0.0.1:PORT/`` URL.

    :param sched_fifo: serve under SCHED_FIFO at this priority (as ``canrig run`` starts its own
        server for a real-time run), so a loaded machine does not starve it.
    """
    server = subprocess.Popen(
        [sys.executable, "-m", "canrig.tools.bus.server", *(["--sched-fifo", str(sched_fifo)] if sched_fifo else [])],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        preexec_fn=sigint_default,
    )
    try:
        assert server.stdout is not None
        url = server.stdout.readline().strip()
        assert url.startswith("ws://127.0.0.1:"), url
        yield url
    finally:
        stop(server, signal.SIGTERM)
        if server.stdout is not None:  # its pipe too, not left to the garbage collector (ResourceWarning)
            server.stdout.close()
