"""One run, end to end: buses, rig, recorder, controller loop, run folder.

Lockstep on the ``virtual`` bus: the controller, the rig and the recorder are three python-can
``virtual`` bus connections on a fresh channel in this process. Every byte between controller and
rig is a real CAN frame through that bus; the rig is serviced while the controller waits.

Ctrl-C (:class:`~tools.interrupts.InterruptGuard`) takes effect at the loop's next wait, after the
rig and the recorder have handled every queued frame; the loop shuts the drives down, the trace is
flushed and the run folder written, and the outcome says ``interrupted`` (exit status 130).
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
from tools.interrupts import InterruptGuard
from tools.recorder import TraceRecorder, reconcile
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
        """0 success, 1 faulted, 130 interrupted."""
        if self.result.interrupted:
            return 130
        return 1 if self.result.faulted else 0


def _trace_name(trace_file: Path, out_dir: Path) -> str:
    """``trace.file`` of metrics.json: relative to the run folder if inside it, else absolute."""
    try:
        return trace_file.resolve().relative_to(out_dir.resolve()).as_posix()
    except ValueError:
        return str(trace_file.resolve())


def run(resolved: Resolved, out_dir: Path, progress: Callable[[int, int], None] | None = None,
        trace_path: Path | None = None) -> RunOutcome:
    """Run *resolved* in lockstep on a fresh virtual channel and write the run folder *out_dir*.

    :param trace_path: the trace file, its format chosen by suffix (default ``out_dir/trace.log``).
    :raises ValueError: if *trace_path* has no trace format's suffix.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    trace_file = Path(trace_path) if trace_path is not None else out_dir / "trace.log"
    with InterruptGuard() as guard:
        return _run(resolved, out_dir, progress, trace_file, guard)


def _run(resolved: Resolved, out_dir: Path, progress: Callable[[int, int], None] | None, trace_file: Path,
         guard: InterruptGuard) -> RunOutcome:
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
        recorder = TraceRecorder(rec_bus, trace_file, tx_ids=CommandFrames(app.node_ids).tx_ids,
                                 sim_period_s=resolved.run.period_s)
        try:
            rig = RigService(rig_bus, RigNode(resolved.rig))
            rig.start()

            def idle() -> None:
                rig.service()
                recorder.drain()
                guard.checkpoint()

            loop = LockstepLoop(ctrl_bus, app, rate_hz=resolved.run.rate_hz, ticks=resolved.run.ticks,
                                params=resolved.controller.controller, idle=idle, progress=progress)
            result = loop.run()
            guard.hold()
            rig.service()
        finally:
            guard.hold()
            recorder.close()
        rig_metrics = rig.metrics()
        per_message = dict(sorted(recorder.counts.items()))
        trace = {"file": _trace_name(recorder.path, out_dir), "format": recorder.format, "frames": recorder.frames,
                 "per_message": per_message,
                 "reconciliation": reconcile(result.frames_sent, rig_metrics["frames_sent"], per_message)}
        metrics = build_metrics(resolved, result, trace_digest=recorder.trace_digest, trace=trace,
                                rig=rig_metrics, joints=app.joints)
        write_run_folder(out_dir, resolved, result, metrics, app.joints)
        return RunOutcome(out_dir=out_dir, metrics=metrics, result=result)
    finally:
        for bus in buses:
            bus.shutdown()
