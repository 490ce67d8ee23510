"""``canrig run --monitor``: the monitor on the run's own bus.

- ``--bus remote`` (and any external bus): ``python -m canrig.tools.monitor`` as a child process
  that joins the same bus (the run's python-can-remote server) before the rig or the controller
  sends anything; it shares the terminal, stops by itself once the bus has been quiet for 2 s
  after the run, and is stopped by its PID if it has not after 15 s.
- ``--bus virtual`` or ``direct``: an in-process bus exists only inside this process, so the monitor runs
  in a thread here, on its own connection to the run's channel, with the terminal view (a
  matplotlib window needs the main thread, which the control loop has). It costs the loop a copy
  of every frame and the GIL now and then: for real-time runs prefer ``--bus remote``.

The monitor never sends, so the run's trace is the same with and without it.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

from canrig.tools.bus.specs import BusSpec

__all__ = ["monitor_attacher"]

Detach = Callable[[], None]


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


def monitor_attacher(
    *, view: str = "auto", record: Path | None = None, rate_hz: float | None = None
) -> Callable[[BusSpec], Detach]:
    """A function that starts the monitor on a run's bus and returns the one that stops it."""

    def attach(spec: BusSpec) -> Detach:
        if spec.in_process:  # virtual or direct: the bus exists only in this process
            return _in_thread(spec, view, record, rate_hz)
        return _child(spec, view, record, rate_hz)

    return attach


def _in_thread(spec: BusSpec, view: str, record: Path | None, rate_hz: float | None) -> Detach:
    from canrig.tools.monitor.listen import MonitorOptions, run_monitor

    bus = spec.open()
    stop = threading.Event()
    opts = MonitorOptions(view="plain" if view == "plain" else "terminal", record=record, rate_hz=rate_hz)
    thread = threading.Thread(target=run_monitor, args=(bus, opts), kwargs={"stop": stop}, name="monitor", daemon=True)
    thread.start()

    def detach() -> None:
        time.sleep(0.2)  # the virtual bus delivers at send time: the last frames are already queued
        stop.set()
        thread.join(10.0)

    return detach


def _child(spec: BusSpec, view: str, record: Path | None, rate_hz: float | None) -> Detach:
    ready = Path(tempfile.mkdtemp(prefix="canrig-monitor-")) / "ready"
    argv = [sys.executable, "-m", "canrig.tools.monitor", *spec.argv(), "--idle-exit", "2", "--ready-file", str(ready)]
    if view != "auto":
        argv += ["--view", view]
    if record is not None:
        argv += ["--record", str(record)]
    if rate_hz is not None:
        argv += ["--rate", repr(rate_hz)]
    proc = subprocess.Popen(
        argv,
        stdin=subprocess.DEVNULL,
        start_new_session=True,
        preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None,  # noqa: PLW1509
    )
    deadline = time.monotonic() + 20.0
    while not ready.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    if not ready.exists():
        _stop(proc)
        raise OSError(f"the monitor (pid {proc.pid}) did not join the bus {spec.describe()} within 20 s")

    def detach() -> None:
        try:
            proc.wait(timeout=15.0)
        except subprocess.TimeoutExpired:
            _stop(proc)
        try:
            ready.unlink()
            ready.parent.rmdir()
        except OSError:
            pass

    return detach


def _stop(proc: subprocess.Popen) -> None:
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        if proc.poll() is not None:
            return
        try:
            os.kill(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(5.0)
        except subprocess.TimeoutExpired:
            continue
