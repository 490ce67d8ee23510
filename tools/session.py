"""One run, end to end: buses, rig, recorder, controller loop, run folder.

Lockstep on the ``virtual`` bus: the controller, the rig and the recorder are three python-can
``virtual`` bus connections on a fresh channel in this process. Every byte between controller and
rig is a real CAN frame through that bus; the rig is serviced while the controller waits.
"""

from __future__ import annotations

import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can

from firmware_py.config import build_app
from firmware_py.encode import CommandFrames
from firmware_py.loop import LockstepLoop, LoopResult
from rig_sim.node import RigNode
from rig_sim.service import RigService
from tools.recorder import TraceRecorder
from tools.rundir import build_metrics, write_run_folder
from tools.runconfig import Resolved

__all__ = ["RunOutcome", "run"]


@dataclass
class RunOutcome:
    """A finished run."""

    out_dir: Path
    metrics: dict[str, Any]
    result: LoopResult

    @property
    def exit_code(self) -> int:
        """0 success, 1 faulted, 2 refused to start (a pre-flight check), 130 interrupted."""
        if self.result.interrupted:
            return 130
        if self.result.refused is not None:
            return 2
        return 1 if self.result.faulted else 0


def run(resolved: Resolved, out_dir: Path, progress: Callable[[int, int], None] | None = None) -> RunOutcome:
    """Run *resolved* in lockstep on a fresh virtual channel and write the run folder *out_dir*."""
    out_dir.mkdir(parents=True, exist_ok=True)
    channel = f"canrig-{uuid.uuid4().hex[:12]}"
    buses: list[can.BusABC] = []
    try:
        ctrl_bus = can.Bus(interface="virtual", channel=channel)
        buses.append(ctrl_bus)
        rig_bus = can.Bus(interface="virtual", channel=channel)
        buses.append(rig_bus)
        rec_bus = can.Bus(interface="virtual", channel=channel)
        buses.append(rec_bus)
        app = build_app(resolved.controller)
        recorder = TraceRecorder(rec_bus, out_dir / "trace.log", tx_ids=CommandFrames(app.node_ids).tx_ids,
                                 sim_period_s=resolved.run.period_s)
        try:
            rig = RigService(rig_bus, RigNode(resolved.rig))
            rig.start()

            def idle() -> None:
                rig.service()
                recorder.drain()

            loop = LockstepLoop(ctrl_bus, app, rate_hz=resolved.run.rate_hz, ticks=resolved.run.ticks,
                                params=resolved.controller.controller, idle=idle, progress=progress)
            result = loop.run()
            rig.service()
        finally:
            recorder.close()
        trace = {"file": recorder.path.name, "frames": recorder.frames, "per_message": dict(sorted(recorder.counts.items()))}
        metrics = build_metrics(resolved, result, trace_digest=recorder.trace_digest, trace=trace,
                                rig=rig.metrics(), joints=app.joints)
        metrics["controller"] = app.diagnostics()
        write_run_folder(out_dir, resolved, result, metrics, app.joints)
        return RunOutcome(out_dir=out_dir, metrics=metrics, result=result)
    finally:
        for bus in buses:
            bus.shutdown()
