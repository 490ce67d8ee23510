"""Real-time scheduling of a process, shared by the controller, the rig and the bus server."""

from __future__ import annotations

import os

__all__ = ["enter_sched_fifo"]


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
