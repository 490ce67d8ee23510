"""What the host did during a run, read from ``/proc`` (Linux; elsewhere the keys say ``None``).

A real-time run that misses deadlines can be let down by the rig, the bus or the machine itself.
:class:`HostSample` reads, at the start and at the end of a run, the counters that tell the
machine's part:

- ``/proc/stat`` ``steal``: time the hypervisor ran other guests on this machine's CPUs (all CPUs);
- ``/proc/self/schedstat``: this process's main thread, time it was runnable but waited for a CPU
  (run-queue delay) and time it ran;
- ``/proc/pressure/cpu`` ``some total``: time in which some runnable task waited for a CPU (PSI;
  absent on kernels without it).

:func:`host_delta` turns two samples into the ``host`` keys of ``metrics.json`` (milliseconds).
Reading costs some 50 us; it is done outside the ticks.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["HostSample", "host_delta"]

PROC = Path("/proc")


def _read(path: Path) -> str | None:
    try:
        return path.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError):
        return None


def _steal_s(proc: Path) -> float | None:
    text = _read(proc / "stat")
    if text is None:
        return None
    fields = text.split("\n", 1)[0].split()
    if len(fields) < 9 or fields[0] != "cpu":
        return None
    return int(fields[8]) / os.sysconf("SC_CLK_TCK")


def _schedstat_s(proc: Path) -> tuple[float, float] | None:
    text = _read(proc / "self" / "schedstat")
    if text is None:
        return None
    fields = text.split()
    if len(fields) < 2:
        return None
    return int(fields[0]) * 1e-9, int(fields[1]) * 1e-9


def _pressure_s(proc: Path) -> float | None:
    text = _read(proc / "pressure" / "cpu")
    if text is None:
        return None
    for line in text.splitlines():
        if line.startswith("some "):
            for item in line.split()[1:]:
                key, _, value = item.partition("=")
                if key == "total":
                    return int(value) * 1e-6
    return None


@dataclass(frozen=True)
class HostSample:
    """One reading of the host's counters (s; ``None`` where the file is missing)."""

    #: hypervisor steal time over all CPUs (s)
    steal_s: float | None
    #: this process's main thread: time on a CPU (s)
    run_s: float | None
    #: this process's main thread: time runnable but waiting for a CPU (s)
    runqueue_s: float | None
    #: PSI: time some task waited for a CPU (s)
    pressure_s: float | None

    @classmethod
    def read(cls, proc: Path = PROC) -> HostSample:
        """Read the counters now (*proc*: where procfs is mounted)."""
        sched = _schedstat_s(proc)
        return cls(
            steal_s=_steal_s(proc),
            run_s=None if sched is None else sched[0],
            runqueue_s=None if sched is None else sched[1],
            pressure_s=_pressure_s(proc),
        )


def _ms(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None else round(1e3 * (b - a), 3)


def host_delta(start: HostSample, end: HostSample) -> dict[str, Any]:
    """What the host did between two samples: ``steal_ms`` (all CPUs), ``runqueue_wait_ms`` and
    ``cpu_ms`` (the loop's thread), ``cpu_pressure_ms`` (PSI ``some``); ``None`` where unreadable."""
    return {
        "steal_ms": _ms(start.steal_s, end.steal_s),
        "runqueue_wait_ms": _ms(start.runqueue_s, end.runqueue_s),
        "cpu_ms": _ms(start.run_s, end.run_s),
        "cpu_pressure_ms": _ms(start.pressure_s, end.pressure_s),
    }
