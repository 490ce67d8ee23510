"""The rig in this process, on its own connection to the run's bus (``[run] rig = "inproc"``).

In lockstep the controller services it between its frames (:meth:`InprocRig.pump`); in real time
it serves its bus in a thread of its own. The rig itself (node, service, fault injector) is built
as the standalone rig builds it (:class:`canrig.rig_sim.onbus.RigOnBus`).
"""

from __future__ import annotations

import threading
from typing import Any

from canrig.rig_sim.node import RigNode
from canrig.rig_sim.onbus import RigOnBus
from canrig.runtime.rt import enter_sched_fifo
from canrig.tools.bus.specs import BusSpec
from canrig.tools.run.config import Resolved

__all__ = ["InprocRig"]


class InprocRig:
    """The rig of *resolved* on a connection of its own to the bus *spec*.

    :param threaded: serve the bus in a thread (real time); otherwise the controller calls
        :meth:`pump` (lockstep).
    :param node: a node built by the caller (default: one built from ``resolved.rig``).
    :raises OSError: the bus cannot be opened.
    """

    def __init__(self, resolved: Resolved, spec: BusSpec, *, threaded: bool = False, node: RigNode | None = None):
        self.synchronous = spec.in_process
        self.rig = RigOnBus(spec.open(), resolved.rig, node=node)
        self.bus = self.rig.bus
        self.service = self.rig.service
        self.rig.start()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        if threaded:
            # in real time the rig thread shares the controller's SCHED_FIFO priority, as a rig process
            # does (it blocks on the bus, never spins); without it, a busy machine starves it
            prio = resolved.controller.realtime.sched_fifo_priority
            self._thread = threading.Thread(target=self._serve, args=(prio,), name="rig", daemon=True)
            self._thread.start()

    def _serve(self, sched_fifo_priority: int) -> None:
        enter_sched_fifo(sched_fifo_priority)  # this thread only; refused (not root): normal scheduling
        self.service.serve(self._stop, 0.01)

    def pump(self) -> int | None:
        """Service the rig; on an in-process bus (synchronous delivery) return how many frames it
        handled, so 0 tells the controller nothing more is coming; elsewhere ``None``."""
        handled = self.service.service()
        return handled if self.synchronous else None

    def metrics(self) -> dict[str, Any]:
        """The rig's counters (``metrics.json`` ``rig``), ``faults_injected`` included."""
        return self.rig.metrics()

    def stop(self) -> None:
        """Stop serving (the thread, or one last service) and shut the rig's connection down."""
        if self._thread is not None:
            self._stop.set()
            self._thread.join(5.0)
        else:
            self.service.service()
        self.bus.shutdown()
