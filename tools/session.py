"""One run, end to end: bus, rig, trace, controller loop, run folder.

Topologies (``[run]`` ``mode``/``rig``/``bus``):

- lockstep, rig ``inproc``: the rig is serviced in this thread while the controller waits;
- real time, rig ``inproc``: the rig serves its own bus connection in a thread of this process;
- rig ``process``: ``python -m rig_sim`` as a child process on the same bus;
- rig ``none``: nothing is started; whatever answers on the bus is the rig (hardware in the loop).

The bus is a fresh ``virtual`` channel, a python-can-remote server started on 127.0.0.1 for the
run (a child process), or an external python-can bus. The trace is what the controller's
interface sees (:class:`tools.recorder.TraceRecorder` fed by the loop). Every child process is
stopped by its PID when the run ends, however it ends; Ctrl-C still shuts the drives down and
writes the complete run folder.

Ctrl-C (:class:`~tools.interrupts.InterruptGuard`) takes effect at a safe point — the loop's
checkpoint, after every queued frame was handled and recorded — never in the middle of a frame;
the loop shuts the drives down, the trace is flushed and the run folder written, and the outcome
says ``interrupted`` (exit status 130).
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dbc.faultbus import FaultyBus, parse_fault
from firmware_py.config import build_app
from firmware_py.loop import ControlLoop, LockstepLoop, LoopResult
from firmware_py.realtime import RealtimeLoop
from rig_sim.node import RigNode
from rig_sim.service import RigService
from tools.buses import BusSpec
from tools.procs import Children, python_module
from tools.interrupts import InterruptGuard
from tools.recorder import TraceRecorder, reconcile
from tools.rundir import build_metrics, write_run_folder
from tools.runconfig import Resolved, write_config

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


class _InprocRig:
    """The rig in this process, on its own bus connection."""

    def __init__(self, resolved: Resolved, spec: BusSpec, threaded: bool) -> None:
        self.synchronous = spec.kind == "virtual"
        self.bus = spec.open()
        self.injector: FaultyBus | None = None
        setup = resolved.rig
        if setup.faults:
            self.injector = self.bus = FaultyBus(self.bus, list(setup.faults), seed=2 * setup.seed + 1,
                                                 period_s=setup.period_s)
        self.service = RigService(self.bus, RigNode(resolved.rig))
        self.service.start()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        if threaded:
            self._thread = threading.Thread(target=self.service.serve, args=(self._stop, 0.01),
                                            name="rig", daemon=True)
            self._thread.start()

    def pump(self) -> int | None:
        """Service the rig; on the virtual bus (synchronous delivery) return how many frames it
        handled, so 0 tells the controller nothing more is coming; elsewhere ``None``."""
        handled = self.service.service()
        return handled if self.synchronous else None

    def metrics(self) -> dict[str, Any]:
        m = self.service.metrics()
        if self.injector is not None:
            m["faults_injected"] = dict(sorted(self.injector.injected.items()))
        return m

    def stop(self) -> None:
        if self._thread is not None:
            self._stop.set()
            self._thread.join(5.0)
        else:
            self.service.service()
        self.bus.shutdown()


def _fifo_args(resolved: Resolved) -> list[str]:
    """Children share the controller's SCHED_FIFO priority in real time (they block, never spin)."""
    prio = resolved.controller.realtime.sched_fifo_priority
    return ["--sched-fifo", str(prio)] if resolved.run.mode == "realtime" and prio else []


def _start_bus(resolved: Resolved, children: Children, out_dir: Path) -> BusSpec:
    run = resolved.run
    if run.bus == "virtual":
        return BusSpec.virtual()
    if run.bus == "remote":
        server = children.start("bus server", python_module("tools.busserver", *_fifo_args(resolved)),
                                out_dir / "busserver.log", capture_stdout=True)
        url = server.readline(timeout_s=20.0)
        return BusSpec("remote", "remote", url)
    return BusSpec("external", run.interface, run.channel, run.bitrate)


def _start_rig_process(resolved: Resolved, children: Children, spec: BusSpec, out_dir: Path) -> Path:
    rig_dir = out_dir / "rig"
    children.start("rig", python_module("rig_sim", "--config", str(out_dir / "config.toml"), "--out",
                                        str(rig_dir), *_fifo_args(resolved), *spec.argv()), out_dir / "rig.log")
    return rig_dir / "rig-metrics.json"


def _trace_name(trace_file: Path, out_dir: Path) -> str:
    """``trace.file`` of metrics.json: relative to the run folder if inside it, else absolute."""
    try:
        return trace_file.resolve().relative_to(out_dir.resolve()).as_posix()
    except ValueError:
        return str(trace_file.resolve())


def run(resolved: Resolved, out_dir: Path, progress: Callable[[int, int], None] | None = None,
        trace_path: Path | None = None) -> RunOutcome:
    """Run *resolved* and write the run folder *out_dir*.

    :param trace_path: the trace file, its format chosen by suffix (default ``out_dir/trace.log``).
    :raises ValueError: if *trace_path* has no trace format's suffix.
    :raises OSError: if a bus cannot be opened or a child process cannot start (nothing is left
        running).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    trace_file = Path(trace_path) if trace_path is not None else out_dir / "trace.log"
    with InterruptGuard() as guard:
        return _run(resolved, out_dir, progress, trace_file, guard)


def _run(resolved: Resolved, out_dir: Path, progress: Callable[[int, int], None] | None, trace_file: Path,
         guard: InterruptGuard) -> RunOutcome:
    run_p = resolved.run
    out_dir.mkdir(parents=True, exist_ok=True)
    write_config(resolved.doc, out_dir / "config.toml")
    realtime = run_p.mode == "realtime"
    children = Children()
    buses: list[Any] = []
    inproc: _InprocRig | None = None
    ctrl_injector: FaultyBus | None = None
    recorder: TraceRecorder | None = None
    rig_metrics_file: Path | None = None
    result: LoopResult | None = None
    try:
        spec = _start_bus(resolved, children, out_dir)
        ctrl_bus = spec.open()
        buses.append(ctrl_bus)
        ctrl_faults = [f for f in map(parse_fault, run_p.faults) if f.side == "ctrl"]
        if ctrl_faults:
            ctrl_injector = ctrl_bus = FaultyBus(ctrl_bus, ctrl_faults, seed=2 * run_p.seed + 2,
                                                 period_s=run_p.period_s)
            buses[-1] = ctrl_bus
        app = build_app(resolved.controller)
        recorder = TraceRecorder(trace_file, deferred=realtime,
                                 sim_period_s=None if realtime else run_p.period_s)
        idle = None
        if run_p.rig == "inproc":
            inproc = _InprocRig(resolved, spec, threaded=realtime)
            if not realtime:
                pump = inproc.pump

                def pump_and_checkpoint() -> int | None:
                    handled = pump()
                    guard.checkpoint()
                    return handled

                idle = pump_and_checkpoint
        elif run_p.rig == "process":
            rig_metrics_file = _start_rig_process(resolved, children, spec, out_dir)
        common: dict[str, Any] = dict(
            rate_hz=run_p.rate_hz, ticks=run_p.ticks, params=resolved.controller.controller,
            boot="reset" if run_p.rig == "none" else "wait", sink=recorder, idle=idle, progress=progress,
            checkpoint=guard.checkpoint,
            should_abort=children.dead if children.started else None,
        )
        loop: ControlLoop
        if realtime:
            loop = RealtimeLoop(ctrl_bus, app, realtime=resolved.controller.realtime, **common)
        else:
            loop = LockstepLoop(ctrl_bus, app, **common)
        result = loop.run()
        guard.hold()
    finally:
        guard.hold()
        if inproc is not None:
            inproc.stop()
        for bus in buses:
            bus.shutdown()
        if recorder is not None:
            recorder.close()
        children.stop_all()
    rig_metrics = inproc.metrics() if inproc is not None else _read_json(rig_metrics_file)
    per_message = dict(sorted(recorder.counts.items()))
    trace = {"file": _trace_name(recorder.path, out_dir), "format": recorder.format, "frames": recorder.frames,
             "per_message": per_message,
             "reconciliation": reconcile(result.frames_sent, (rig_metrics or {}).get("frames_sent", {}), per_message)}
    metrics = build_metrics(resolved, result, trace_digest=recorder.trace_digest, trace=trace,
                            rig=rig_metrics, joints=app.joints)
    metrics["controller"] = app.diagnostics()
    if children.exit_codes:
        metrics["children"] = children.exit_codes
    injected: dict[str, int] = dict((rig_metrics or {}).get("faults_injected", {}))
    if ctrl_injector is not None:
        injected.update(ctrl_injector.injected)
    metrics["faults_injected"] = dict(sorted(injected.items()))
    write_run_folder(out_dir, resolved, result, metrics, app.joints)
    return RunOutcome(out_dir=out_dir, metrics=metrics, result=result)


def _read_json(path: Path | None) -> dict[str, Any] | None:
    if path is None or not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None
