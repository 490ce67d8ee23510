"""Time stamps of a frame's hops across processes, per tick, for ``canrig hops``.

Each process on the real-time path (controller, bus hub, rig) marks the moments a tick's SYNC and
its feedback frame pass through it, on ``time.perf_counter`` -- ``CLOCK_MONOTONIC`` on Linux, one
clock for every process of the machine, so marks of different processes subtract. A
:class:`HopLog` holds one float64 array per hop, indexed by tick (grown as ticks come, ``nan``
where a hop was not seen), and writes them to one file at the end: a JSON header line (process,
hop names, ticks) followed by the arrays, raw. :func:`read_hops` reads such a file back.

Marking costs one list store; nothing is formatted or written while the run goes. The tick of a
frame is the controller's tick index; the hub and the rig, which only see the SYNC counter
(1..240), count periods from the first SYNC with :func:`canrig.dbc.e2e.counter_delta`.
"""

from __future__ import annotations

import json
import math
import time
from array import array
from collections.abc import Callable, Sequence
from pathlib import Path

from canrig.dbc.e2e import counter_delta

__all__ = ["HopLog", "TickCounter", "read_hops"]

_NAN = math.nan


class HopLog:
    """Marks of named hops, per tick.

    :param process: who writes it (``controller``, ``hub``, ``rig``).
    :param hops: the hop names, in the order the frame passes them.
    :param clock: the clock (s); ``time.perf_counter`` unless a test injects one.
    """

    def __init__(self, process: str, hops: Sequence[str], clock: Callable[[], float] = time.perf_counter) -> None:
        self.process = process
        self.hops = tuple(hops)
        self.clock = clock
        self._cols: list[array[float]] = [array("d") for _ in self.hops]

    def mark(self, hop: int, tick: int, t: float | None = None) -> None:
        """Hop number *hop* (index into :attr:`hops`) of tick *tick* happens now (or at *t*)."""
        if tick < 0:
            return
        col = self._cols[hop]
        if tick >= len(col):
            col.extend([_NAN] * (tick + 1024 - len(col)))
        col[tick] = self.clock() if t is None else t

    @property
    def ticks(self) -> int:
        """One past the last tick marked anywhere (an upper bound)."""
        return max((len(c) for c in self._cols), default=0)

    def write(self, path: str | Path) -> None:
        """Header line, then every hop's array (float64, native order), each :attr:`ticks` long."""
        n = self.ticks
        with open(path, "wb") as fh:
            fh.write((json.dumps({"process": self.process, "hops": list(self.hops), "ticks": n}) + "\n").encode())
            for col in self._cols:
                if len(col) < n:
                    col.extend([_NAN] * (n - len(col)))
                col[:n].tofile(fh)


def read_hops(path: str | Path) -> tuple[str, dict[str, array[float]]]:
    """``(process, {hop: marks per tick})`` of a file :meth:`HopLog.write` wrote.

    :raises ValueError: if the file is not one.
    """
    with open(path, "rb") as fh:
        try:
            head = json.loads(fh.readline())
            names, n = head["hops"], int(head["ticks"])
        except (ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"{path}: not a hop log ({exc})") from None
        out: dict[str, array[float]] = {}
        for name in names:
            col: array[float] = array("d")
            col.fromfile(fh, n)
            out[name] = col
    return str(head.get("process", "")), out


class TickCounter:
    """The controller's tick index from the SYNC counters a node sees: periods since the first SYNC
    (the counter wraps at 240; a skipped tick advances it by the periods that passed)."""

    def __init__(self) -> None:
        self.tick = -1
        self._last = 0

    def on_sync(self, counter: int) -> int:
        """The tick of the SYNC carrying *counter*."""
        if self.tick < 0:
            self.tick = 0
        else:
            self.tick += counter_delta(self._last, counter)
        self._last = counter
        return self.tick
