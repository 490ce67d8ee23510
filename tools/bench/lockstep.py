"""One lockstep run of the bench, timed: the lockstep run as ``canrig run`` wires it
(:func:`canrig.tools.run.lockstep.lockstep`: :class:`canrig.firmware_py.loop.LockstepLoop` against the
in-process rig), the trace recorder timing its own batches, the samples streaming to disk; seconds
per tick on two clocks (wall, and the loop thread's CPU time), start-up and shut-down excluded.
Used by the closed-loop section (:mod:`canrig.tools.bench.closedloop`), the ablation and the
recorder's paired rounds (:mod:`canrig.tools.bench.recorder`)."""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path
from typing import Any

from canrig.rig_sim.node import RigNode
from canrig.tools.bus.specs import BusSpec
from canrig.tools.run.config import resolve
from canrig.tools.run.lockstep import lockstep
from canrig.tools.trace.recorder import TraceRecorder

__all__ = ["CLOCKS", "PAIRS", "spare_cpu"]

#: The closed loops of (a) and (b): JSON key -> (plant, law).
PAIRS = {"sea_rise_fir": ("sea", "rise-fir"), "arm2_atan": ("arm2", "atan")}


#: The two clocks every figure is taken on.
CLOCKS = ("wall", "cpu")


def spare_cpu() -> bool:
    """This process may run on two CPUs or more: the bench's traced lockstep contender then writes
    its trace through a writer process, as every lockstep run did before 2026-12-22, so that its
    figures compare with the earlier ones (docs/performance.md)."""
    try:
        return len(os.sched_getaffinity(0)) > 1
    except AttributeError:  # not Linux
        return (os.cpu_count() or 1) > 1


def _now() -> tuple[float, float]:
    return time.perf_counter(), time.thread_time()


def _per(t0: tuple[float, float], t1: tuple[float, float], n: int) -> dict[str, float]:
    return {"wall": (t1[0] - t0[0]) / n, "cpu": (t1[1] - t0[1]) / n}


def _min(a: dict[str, float] | None, b: dict[str, float]) -> dict[str, float]:
    """Per figure, the least of two runs' (each figure on its own: the least disturbed)."""
    return dict(b) if a is None else {c: min(a[c], b[c]) for c in b}


def _lockstep_tick_s(
    plant: str, law: str, ticks: int, generic_physics: bool = False, bus: str = "direct", trace: bool = True
) -> float:
    """Seconds per tick of a full lockstep run (start-up and shut-down excluded).

    :param generic_physics: integrate with the generic RK4 on ``plant.derivatives`` at 10 sub-steps (what
        the rig did before the plants' unrolled RK4 and per-plant step), to measure what they buy.
    :param bus: ``virtual`` (python-can's) or ``direct`` (canrig's lean in-process bus).
    :param trace: record the trace (candump file and digest), as every run does.
    """
    return _lockstep_run(plant, law, ticks, generic_physics, bus, trace)[0]["wall"]


class _TimedRecorder(TraceRecorder):
    """The trace recorder, timing its own batches on the loop's thread (thread CPU time)."""

    def __init__(self, *args: Any, **kw: Any) -> None:
        super().__init__(*args, **kw)
        self.thread_cpu_s = 0.0

    def _write(self, frames: list[tuple]) -> None:
        t0 = time.thread_time()
        super()._write(frames)
        self.thread_cpu_s += time.thread_time() - t0


def _lockstep_run(
    plant: str,
    law: str,
    ticks: int,
    generic_physics: bool = False,
    bus: str = "direct",
    trace: bool = True,
    process: bool | None = None,
) -> tuple[dict[str, float], str | None]:
    """Seconds per tick per clock of a lockstep run, and its ``trace_digest`` (``None`` without
    a trace). With a trace, the figures also hold ``recorder_cpu`` (the recorder's batches on the
    loop's thread, s per tick) and, with a writer process, ``writer_cpu`` (its CPU time for the
    frames, s per tick, its start-up left out).

    :param process: the recorder's writer process (``None``: where there is a :func:`spare_cpu`).
    """
    r = resolve(None, {"plant": plant, "law": law, "duration_s": ticks / 1000.0})
    spec = BusSpec.direct() if bus == "direct" else BusSpec.virtual()
    node = None
    if generic_physics:
        node = RigNode(r.rig)
        node.world.advance, node.world.substeps = None, 10
    marks: dict[int, tuple[float, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        writer = spare_cpu() if process is None else process
        rec = _TimedRecorder(Path(tmp) / "trace.log", sim_period_s=r.run.period_s, process=writer) if trace else None
        if rec is not None:
            rec.wait_ready()  # a writer process's start (~0.3 s of CPU) is not a per-tick cost
        try:
            with lockstep(
                r,
                spec,
                sink=rec,
                samples_to=Path(tmp) / "samples.f64",
                progress=lambda k, _n: marks.__setitem__(k, _now()),
                progress_every=max(1, ticks // 10),
                node=node,
            ) as wired:
                res = wired.run()
        finally:
            if rec is not None:
                rec.close()
    if res.faulted or len(marks) < 2:
        raise RuntimeError(f"bench lockstep {plant}/{law} did not run cleanly: {res.faults}")
    ks = sorted(marks)
    per = _per(marks[ks[0]], marks[ks[-1]], ks[-1] - ks[0])
    if rec is not None:
        per["recorder_cpu"] = rec.thread_cpu_s / res.ticks
        if rec.writer_frames_cpu_s is not None:
            per["writer_cpu"] = rec.writer_frames_cpu_s / res.ticks
    return per, None if rec is None else rec.trace_digest
