"""Real-time scheduling of a process, shared by the controller, the rig and the bus server."""

from __future__ import annotations

import gc
import os

__all__ = ["enter_sched_fifo", "pin_cpus", "quiet_gc"]


def enter_sched_fifo(priority: int) -> str | None:
    """Put the calling thread under SCHED_FIFO at *priority* (1..99).

    Never spin without sleeping under SCHED_FIFO: RT throttling then stalls the process.

    :returns: ``None`` on success, else why it was refused (not root, no CAP_SYS_NICE, ...).
    """
    if not priority:
        return None
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as exc:
        return f"SCHED_FIFO priority {priority} refused: {exc}"
    return None


def pin_cpus(cpus: list[int] | tuple[int, ...] | None) -> str | None:
    """Let the calling process (and the threads it starts afterwards) run on *cpus* only.

    :returns: ``None`` on success or when *cpus* is empty, else why it was refused.
    """
    if not cpus:
        return None
    try:
        os.sched_setaffinity(0, set(cpus))
    except (OSError, ValueError, AttributeError) as exc:
        return f"CPU affinity {sorted(set(cpus))} refused: {exc}"
    return None


def quiet_gc() -> None:
    """Keep the garbage collector's full passes short from now on: collect once, then freeze
    everything alive (``gc.freeze``), so later collections only look at objects made since.

    A process that serves frames for ever (the rig, the bus server) allocates a few containers per
    frame; every 10 000 ticks or so the collector's oldest generation is due, and without the
    freeze it walks every object the imports made (cantools, python-can: some 10^5) for tens of
    milliseconds -- several control periods without an answer. Collection stays enabled (the
    process may run for days); only the start-up's objects are exempt.
    """
    gc.collect()
    gc.freeze()
