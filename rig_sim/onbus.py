"""The rig on a bus: its node, the service that carries frames between node and bus, and the rig
side's fault injector, built the same way wherever the rig runs.

The standalone rig (``python -m canrig.rig_sim``, :mod:`canrig.rig_sim.cli`) and the in-process
rig of ``canrig run``, ``canrig sweep`` and ``canrig bench`` (:mod:`canrig.tools.run.inproc`) both
build their rig here, so the seed of the injector (:func:`canrig.runtime.seeds.run_seeds`) and the
``faults_injected`` of ``rig-metrics.json`` / ``metrics.json`` come from one place.
"""

from __future__ import annotations

from typing import Any

import can

from canrig.rig_sim.config import RigSetup
from canrig.rig_sim.node import RigNode
from canrig.rig_sim.service import RigService
from canrig.runtime.faultbus import FaultyBus
from canrig.runtime.seeds import run_seeds

__all__ = ["RigOnBus"]


class RigOnBus:
    """The rig of *setup* on *bus*: node, service and, when ``setup.faults`` is not empty, the
    injector between them and the bus.

    :param bus: the rig's own connection to the bus (shut down by its owner, through :attr:`bus`).
    :param setup: the rig's settings (plant, power-on period, seed, faults).
    :param locked_period_us: only accept this cycle period from the master (``--rate``; ``None``:
        any).
    :param node: a node built by the caller (a bench that changes how it integrates); default one
        built from *setup*.
    """

    def __init__(
        self,
        bus: can.BusABC,
        setup: RigSetup,
        *,
        locked_period_us: int | None = None,
        node: RigNode | None = None,
    ) -> None:
        self.injector: FaultyBus | None = None
        if setup.faults:
            seed = run_seeds(setup.seed).rig_faults
            self.injector = bus = FaultyBus(bus, list(setup.faults), seed=seed, period_s=setup.period_s)
        #: the bus the rig sends on (the injector, when there is one)
        self.bus: can.BusABC = bus
        self.node = node if node is not None else RigNode(setup, locked_period_us=locked_period_us)
        self.service = RigService(bus, self.node)

    def start(self) -> None:
        """Boot the drives (their boot-up heartbeats go out)."""
        self.service.start()

    def metrics(self) -> dict[str, Any]:
        """The service's counters (``rig-metrics.json``), with ``faults_injected`` when injecting."""
        m = self.service.metrics()
        if self.injector is not None:
            m["faults_injected"] = dict(sorted(self.injector.injected.items()))
        return m
