"""The drives' heartbeat producer (CiA 301, object 0x1017) on the clock the I/O layer injects.

A drive beats every 0x1017 ms of its own time, in every NMT state but boot-up. Its time is what the
I/O layer gives it: when the rig serves a real-time bus (:meth:`canrig.rig_sim.service.RigService.serve`)
that is the wall clock, from power-on, so a master that waits for a heartbeat before it starts SYNC
sees one; when it serves a lockstep master (0x2F10 = 1, or the in-process rig of a lockstep run)
it is the simulated time, the SYNC count times the period, and the beats go out with the SYNC of
their time (the node's SYNC handling), so traces stay byte-identical. No clock is read here.
"""

from __future__ import annotations

__all__ = ["HeartbeatTimer"]


class HeartbeatTimer:
    """When each drive's next heartbeat is due, on an injected clock (s)."""

    def __init__(self, nodes: tuple[int, ...] | list[int]) -> None:
        self._next: dict[int, float | None] = dict.fromkeys(nodes)

    def restart(self, node: int | None = None) -> None:
        """Start *node*'s timer again (every node's: ``None``) at the next :meth:`due` (boot-up,
        a new 0x1017)."""
        for n in self._next if node is None else (node,):
            self._next[n] = None

    def due(self, now_s: float, period_ms: dict[int, int]) -> list[int]:
        """The drives whose heartbeat is due at *now_s*, with producer times *period_ms* (0: off).

        A timer that fell behind by more than a period beats once and restarts from *now_s*
        (never a burst of heartbeats).
        """
        out = []
        for n, ms in period_ms.items():
            if not ms:
                self._next[n] = None
                continue
            nxt = self._next[n]
            period = ms / 1000.0
            if nxt is None:
                self._next[n] = now_s + period
            elif now_s >= nxt:
                out.append(n)
                self._next[n] = nxt + period if now_s < nxt + period else now_s + period
        return out

    def next_due(self) -> float | None:
        """The earliest time a heartbeat is due (``None``: none armed)."""
        times = [t for t in self._next.values() if t is not None]
        return min(times) if times else None
