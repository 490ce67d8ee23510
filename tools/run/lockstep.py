"""One lockstep run, wired: the controller's :class:`~canrig.firmware_py.loop.LockstepLoop` against
the in-process rig, with the run's bring-up settings, its injected faults and a recorder or none.

Every lockstep run with an in-process rig is wired here — ``canrig run`` (and ``canrig report``,
whose runs are ``canrig run``\\ 's, :mod:`canrig.tools.run.session`), ``canrig sweep``
(:mod:`canrig.tools.sweep.runner`) and ``canrig bench`` (:mod:`canrig.tools.bench.lockstep`) — so
that whatever ``config.toml`` says reaches all of them alike: ``[run] profile`` and
``[controller.drive]`` (the SDO bring-up, :attr:`~canrig.firmware_py.config.ControllerSetup.bringup`),
``[run] faults`` on both sides, seeded by :func:`canrig.runtime.seeds.run_seeds`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import can

from canrig.firmware_py.apps.base import App
from canrig.firmware_py.config import build_app
from canrig.firmware_py.loop import LockstepLoop
from canrig.firmware_py.result import FrameSink, LoopResult
from canrig.rig_sim.node import RigNode
from canrig.runtime.faultbus import FaultyBus, parse_fault
from canrig.runtime.seeds import run_seeds
from canrig.tools.bus.specs import BusSpec
from canrig.tools.run.config import Resolved, RunParams
from canrig.tools.run.inproc import InprocRig
from canrig.tools.run.samples import SampleStream

__all__ = ["Lockstep", "controller_bus", "lockstep"]


def controller_bus(spec: BusSpec, run: RunParams) -> tuple[can.BusABC, FaultyBus | None]:
    """The controller's connection to *spec*, behind its fault injector when ``run.faults`` has
    ``ctrl:`` faults; returns the bus to use and the injector (``None`` without).

    :raises OSError: the bus cannot be opened.
    """
    bus = spec.open()
    faults = [f for f in map(parse_fault, run.faults) if f.side == "ctrl"]
    if not faults:
        return bus, None
    injector = FaultyBus(bus, faults, seed=run_seeds(run.seed).ctrl_faults, period_s=run.period_s)
    return injector, injector


@dataclass
class Lockstep:
    """A wired lockstep run (:func:`lockstep`): call :meth:`run` once."""

    #: the controller's application (its joints, columns, diagnostics)
    app: App
    #: the controller's loop
    loop: LockstepLoop
    #: the rig (its :meth:`~canrig.tools.run.inproc.InprocRig.metrics` hold the rig side's faults)
    rig: InprocRig
    #: the controller side's fault injector, if any (its ``injected`` counts)
    ctrl_injector: FaultyBus | None

    def run(self) -> LoopResult:
        """Run the loop to its end (or its fault, or a refused pre-flight check)."""
        return self.loop.run()


def _then(pump: Callable[[], int | None], check: Callable[[], None]) -> Callable[[], int | None]:
    """*pump*, then *check* (the loop's idle: the rig serviced, then a safe point)."""

    def idle() -> int | None:
        handled = pump()
        check()
        return handled

    return idle


@contextmanager
def lockstep(
    resolved: Resolved,
    spec: BusSpec | None = None,
    *,
    sink: FrameSink | None = None,
    samples_to: Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    progress_every: int = 250,
    checkpoint: Callable[[], None] | None = None,
    should_abort: Callable[[], str | None] | None = None,
    node: RigNode | None = None,
) -> Iterator[Lockstep]:
    """Wire the lockstep run of *resolved* on the bus *spec* (default a fresh ``direct`` channel);
    on leaving, the rig and both connections are shut down (the *sink* is its owner's to close).

    :param sink: the trace recorder (``None``: no trace).
    :param samples_to: stream the loop's rows to this file (:class:`~canrig.tools.run.samples.SampleStream`;
        ``None``: they are kept in the :class:`~canrig.firmware_py.result.LoopResult`).
    :param progress: called with (tick, ticks) every *progress_every* ticks.
    :param checkpoint: called after every time the rig was serviced (a safe point for Ctrl-C,
        :class:`~canrig.tools.run.interrupts.InterruptGuard`) and by the loop itself.
    :param should_abort: polled by the loop; a reason ends the run.
    :param node: the rig's node, built by the caller (a bench that changes its integration).
    :raises OSError: a bus cannot be opened (nothing is left open).
    """
    spec = spec or BusSpec.direct()
    bus, injector = controller_bus(spec, resolved.run)
    rig: InprocRig | None = None
    try:
        app = build_app(resolved.controller)
        rig = InprocRig(resolved, spec, node=node)
        # on an in-process bus the pump is the service itself (one call less per wait of the loop)
        pump = rig.service.service if rig.synchronous else rig.pump
        idle = pump if checkpoint is None else _then(pump, checkpoint)
        loop = LockstepLoop(
            bus,
            app,
            rate_hz=resolved.run.rate_hz,
            ticks=resolved.run.ticks,
            params=resolved.controller.controller,
            bringup=resolved.controller.bringup,
            sink=sink,
            idle=idle,
            progress=progress,
            progress_every=progress_every,
            checkpoint=checkpoint,
            should_abort=should_abort,
            samples=None if samples_to is None else SampleStream(samples_to, app.columns),
        )
        yield Lockstep(app=app, loop=loop, rig=rig, ctrl_injector=injector)
    finally:
        if rig is not None:
            rig.stop()
        bus.shutdown()
