"""One run, end to end: bus, rig, trace, controller loop, run folder.

Topologies (``[run]`` ``mode``/``rig``/``bus``):

- lockstep, rig ``inproc``: the rig is serviced in this thread while the controller waits;
- real time, rig ``inproc``: the rig serves its own bus connection in a thread of this process;
- rig ``process``: ``python -m canrig.rig_sim`` as a child process on the same bus;
- rig ``none``: nothing is started; whatever answers on the bus is the rig (hardware in the loop);
  ``metrics.json`` ``rig`` is then what the bus showed of it (:class:`~canrig.tools.bus.view.BusView`).

The bus is a fresh ``direct`` channel (canrig's lean in-process bus), a fresh ``virtual`` channel
(python-can's), a python-can-remote server started on 127.0.0.1 for the
run (a child process), or an external python-can bus. The trace is what the controller's
interface sees (:class:`canrig.tools.trace.recorder.TraceRecorder` fed by the loop). Every child process is
stopped by its PID when the run ends, however it ends; Ctrl-C still shuts the drives down and
writes the complete run folder.

Ctrl-C (:class:`~canrig.tools.run.interrupts.InterruptGuard`) takes effect at a safe point — the loop's
checkpoint, after every queued frame was handled and recorded — never in the middle of a frame;
the loop shuts the drives down, the trace is flushed and the run folder written, and the outcome
says ``interrupted`` (exit status 130).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from canrig.firmware_py.apps.base import App
from canrig.firmware_py.config import build_app
from canrig.firmware_py.loop import ControlLoop, LockstepLoop, LoopResult
from canrig.firmware_py.realtime import CONTROLLER_HOPS, RealtimeLoop
from canrig.runtime.faultbus import FaultyBus
from canrig.runtime.hops import HopLog
from canrig.runtime.rt import pin_cpus
from canrig.tools.bus.specs import BusSpec
from canrig.tools.bus.view import BusView
from canrig.tools.run.config import Resolved, write_config
from canrig.tools.run.folder import build_metrics, write_run_folder
from canrig.tools.run.inproc import InprocRig
from canrig.tools.run.interrupts import InterruptGuard
from canrig.tools.run.lockstep import controller_bus, lockstep
from canrig.tools.run.procs import Children, python_module
from canrig.tools.run.samples import SampleStream
from canrig.tools.trace.recorder import TRACE_WRITERS, TraceRecorder, reconcile

__all__ = ["HOP_FILES", "RunOptions", "RunOutcome", "run"]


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


def _fifo_args(resolved: Resolved) -> list[str]:
    """Children share the controller's SCHED_FIFO priority in real time (they block, never spin)."""
    prio = resolved.controller.realtime.sched_fifo_priority
    return ["--sched-fifo", str(prio)] if resolved.run.mode == "realtime" and prio else []


@dataclass(frozen=True)
class RunOptions:
    """How a run is carried out, beyond its configuration (nothing here changes the trace).

    :ivar relay: the bus server of ``bus = "remote"``: ``hub`` (canrig's one-thread relay) or
        ``can-remote`` (python-can-remote's RemoteServer); both speak python-can-remote's protocol.
    :ivar hops: mark every tick's hops in the controller, the bus server (hub) and the rig process,
        into ``hops-*.bin`` in the run folder (``canrig hops``).
    :ivar cpus: CPU affinity per process (``controller``, ``rig``, ``server``), e.g.
        ``{"controller": (1,), "rig": (0,), "server": (0,)}``; empty: the scheduler decides.
    :ivar trace_writer: who writes a lockstep run's trace file: ``run`` (the run itself, default)
        or ``process`` (a writer process beside it, :mod:`canrig.tools.trace.writer`); the file is
        byte for byte the same. A real-time run always writes it itself, in the waits between ticks.
    :ivar plot: draw ``plot.png`` into the run folder (``canrig run --no-plot``: not); about 0.2 s
        of CPU a run, matplotlib's, which a run that only wants its numbers or its trace saves.
    """

    relay: str = "hub"
    hops: bool = False
    cpus: dict[str, tuple[int, ...]] = field(default_factory=dict)
    trace_writer: str = "run"
    plot: bool = True

    def __post_init__(self) -> None:
        if self.trace_writer not in TRACE_WRITERS:
            raise ValueError(f"trace_writer {self.trace_writer!r}: expected one of {', '.join(TRACE_WRITERS)}")

    def cpu_args(self, process: str) -> list[str]:
        return [a for c in self.cpus.get(process, ()) for a in ("--cpu", str(c))]


#: Hop files in the run folder, per process.
HOP_FILES = {"controller": "hops-controller.bin", "hub": "hops-hub.bin", "rig": "hops-rig.bin"}


def _start_bus(resolved: Resolved, children: Children, out_dir: Path, options: RunOptions) -> BusSpec:
    run = resolved.run
    if run.bus == "direct":
        return BusSpec.direct()
    if run.bus == "virtual":
        return BusSpec.virtual()
    if run.bus == "remote":
        server = children.start(
            "bus server",
            python_module(
                "canrig.tools.bus.server",
                "--relay",
                options.relay,
                *_fifo_args(resolved),
                *options.cpu_args("server"),
                *(["--hops", str(out_dir / HOP_FILES["hub"])] if options.hops and options.relay == "hub" else []),
            ),
            out_dir / "busserver.log",
            capture_stdout=True,
        )
        url = server.readline(timeout_s=20.0)
        return BusSpec("remote", "remote", url)
    return BusSpec("external", run.interface, run.channel, run.bitrate)


def _start_rig_process(
    resolved: Resolved, children: Children, spec: BusSpec, out_dir: Path, options: RunOptions
) -> Path:
    rig_dir = out_dir / "rig"
    children.start(
        "rig",
        python_module(
            "canrig.rig_sim",
            "--config",
            str(out_dir / "config.toml"),
            "--out",
            str(rig_dir),
            *_fifo_args(resolved),
            *options.cpu_args("rig"),
            *(["--hops", str(out_dir / HOP_FILES["rig"])] if options.hops else []),
            *spec.argv(),
        ),
        out_dir / "rig.log",
    )
    return rig_dir / "rig-metrics.json"


def _trace_name(trace_file: Path, out_dir: Path) -> str:
    """``trace.file`` of metrics.json: relative to the run folder if inside it, else absolute."""
    try:
        return trace_file.resolve().relative_to(out_dir.resolve()).as_posix()
    except ValueError:
        return str(trace_file.resolve())


def run(
    resolved: Resolved,
    out_dir: Path,
    progress: Callable[[int, int], None] | None = None,
    trace_path: Path | None = None,
    options: RunOptions | None = None,
    monitor: Callable[[BusSpec], Callable[[], None]] | None = None,
) -> RunOutcome:
    """Run *resolved* and write the run folder *out_dir*.

    :param trace_path: the trace file, its format chosen by suffix (default ``out_dir/trace.log``).
    :param options: relay, hop marks, CPU affinity (:class:`RunOptions`; defaults otherwise).
    :param monitor: called with the run's bus as soon as it exists, before any node sends (``canrig
        run --monitor``); it returns the function that stops it once the loop has ended, before
        the bus server is stopped.
    :raises ValueError: if *trace_path* has no trace format's suffix.
    :raises OSError: if a bus cannot be opened or a child process cannot start (nothing is left
        running).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    trace_file = Path(trace_path) if trace_path is not None else out_dir / "trace.log"
    options = options or RunOptions()
    pinned = os.sched_getaffinity(0) if options.cpus.get("controller") else None
    try:
        with InterruptGuard() as guard:
            guard.arm()  # the loop checkpoints from its first wait on; a Ctrl-C before waits for it
            return _run(resolved, out_dir, progress, trace_file, guard, options, monitor)
    finally:
        if pinned is not None:
            pin_cpus(tuple(pinned))


def _run(
    resolved: Resolved,
    out_dir: Path,
    progress: Callable[[int, int], None] | None,
    trace_file: Path,
    guard: InterruptGuard,
    options: RunOptions,
    monitor: Callable[[BusSpec], Callable[[], None]] | None = None,
) -> RunOutcome:
    run_p = resolved.run
    out_dir.mkdir(parents=True, exist_ok=True)
    write_config(resolved.doc, out_dir / "config.toml")
    realtime = run_p.mode == "realtime"
    children = Children()
    buses: list[Any] = []
    inproc: InprocRig | None = None  # in real time (a thread); in lockstep, lockstep_rig
    lockstep_rig: InprocRig | None = None
    ctrl_injector: FaultyBus | None = None
    recorder: TraceRecorder | None = None
    view: BusView | None = None
    rig_metrics_file: Path | None = None
    result: LoopResult | None = None
    detach: Callable[[], None] | None = None
    app: App | None = None
    hops: HopLog | None = None
    try:
        spec = _start_bus(resolved, children, out_dir, options)
        if monitor is not None:
            detach = monitor(spec)
        recorder = TraceRecorder(
            trace_file,
            deferred=realtime,
            sim_period_s=None if realtime else run_p.period_s,
            process=options.trace_writer == "process",
        )
        if not realtime and run_p.rig == "inproc":  # the one lockstep wiring (tools/run/lockstep.py)
            with lockstep(
                resolved,
                spec,
                sink=recorder,
                samples_to=out_dir / ".samples.f64",
                progress=progress,
                checkpoint=guard.checkpoint,
                should_abort=children.dead if children.started else None,  # a bus server
            ) as wired:
                app, lockstep_rig, ctrl_injector = wired.app, wired.rig, wired.ctrl_injector
                result = wired.run()
                guard.hold()
        else:
            ctrl_bus, ctrl_injector = controller_bus(spec, run_p)
            buses.append(ctrl_bus)
            app = build_app(resolved.controller)
            if run_p.rig == "inproc":
                inproc = InprocRig(resolved, spec, threaded=True)
            elif run_p.rig == "process":
                rig_metrics_file = _start_rig_process(resolved, children, spec, out_dir, options)
            else:  # a rig canrig did not start: its counters are what the bus shows (tools/bus/view.py)
                view = BusView(recorder, run_p.period_s)
            common: dict[str, Any] = dict(
                rate_hz=run_p.rate_hz,
                ticks=run_p.ticks,
                params=resolved.controller.controller,
                boot="reset" if run_p.rig == "none" else "wait",
                sink=view if view is not None else recorder,
                progress=progress,
                checkpoint=guard.checkpoint,
                should_abort=children.dead if children.started else None,
                bringup=resolved.controller.bringup,
                samples=SampleStream(out_dir / ".samples.f64", app.columns),
            )
            loop: ControlLoop
            if realtime:
                if options.cpus.get("controller"):
                    refused = pin_cpus(options.cpus["controller"])
                    if refused:
                        raise OSError(refused)
                if options.hops:
                    hops = HopLog("controller", CONTROLLER_HOPS)
                loop = RealtimeLoop(ctrl_bus, app, realtime=resolved.controller.realtime, hops=hops, **common)
            else:
                loop = LockstepLoop(ctrl_bus, app, **common)
            result = loop.run()
            guard.hold()
        if hops is not None:
            hops.write(out_dir / HOP_FILES["controller"])
    finally:
        guard.hold()
        if inproc is not None:
            inproc.stop()
        for bus in buses:
            bus.shutdown()
        if recorder is not None:
            recorder.close()
        if detach is not None:
            detach()
        children.stop_all()
    rig_metrics: dict[str, Any] | None
    if lockstep_rig is not None:
        rig_metrics = lockstep_rig.metrics()
    elif inproc is not None:
        rig_metrics = inproc.metrics()
    elif view is not None:
        rig_metrics = view.metrics()
    else:
        rig_metrics = _read_json(rig_metrics_file)
    per_message = dict(sorted(recorder.counts.items()))
    trace = {
        "file": _trace_name(recorder.path, out_dir),
        "format": recorder.format,
        "frames": recorder.frames,
        "written_by": "writer process" if recorder.writer_cpu_s is not None else "run",
        "per_message": per_message,
        "reconciliation": reconcile(result.frames_sent, (rig_metrics or {}).get("frames_sent", {}), per_message),
    }
    metrics = build_metrics(
        resolved, result, trace_digest=recorder.trace_digest, trace=trace, rig=rig_metrics, joints=app.joints
    )
    metrics["controller"] = app.diagnostics()
    if children.exit_codes:
        metrics["children"] = children.exit_codes
    injected: dict[str, int] = dict((rig_metrics or {}).get("faults_injected", {}))
    if ctrl_injector is not None:
        injected.update(ctrl_injector.injected)
    metrics["faults_injected"] = dict(sorted(injected.items()))
    write_run_folder(out_dir, resolved, result, metrics, app.joints, plot=options.plot)
    return RunOutcome(out_dir=out_dir, metrics=metrics, result=result)


def _read_json(path: Path | None) -> dict[str, Any] | None:
    if path is None or not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None
