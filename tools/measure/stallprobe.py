"""``python -m canrig.tools.measure.stallprobe``: how often this machine takes a CPU away for milliseconds.

One process per CPU, pinned to it under SCHED_FIFO (priority 40, above every canrig process),
sleeps 200 us in a loop and records every gap between two wake-ups longer than 1 ms. Nothing else
of ours runs on that CPU at that priority, so a long gap is time the CPU was not ours to have: the
hypervisor running another guest on it (the ``steal`` column of ``/proc/stat``, printed too), an
interrupt storm, or a higher-priority kernel thread. A 1 kHz loop that holds the last command for
at most 2 ticks faults on any gap over 3 ms on its path; this says how many there are.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from multiprocessing import get_context

__all__ = ["add_arguments", "main", "probe", "run"]


def probe(cpu: int, duration_s: float, threshold_s: float = 1e-3, priority: int = 40) -> list[float]:
    """Gaps longer than *threshold_s* seen on *cpu* in *duration_s* (s)."""
    try:
        os.sched_setaffinity(0, {cpu})
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError):
        pass  # measured under normal scheduling then: the gaps include other processes
    gaps = []
    end = time.perf_counter() + duration_s
    last = time.perf_counter()
    while last < end:
        time.sleep(0.0002)
        now = time.perf_counter()
        if now - last > threshold_s:
            gaps.append(now - last)
        last = now
    return gaps


def _steal_ms() -> float:
    with open("/proc/stat") as fh:
        fields = fh.readline().split()
    return int(fields[8]) * 1000.0 / os.sysconf("SC_CLK_TCK") if len(fields) > 8 else float("nan")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``canrig stallprobe`` (and of ``python -m canrig.tools.stallprobe``)."""
    p.add_argument("--duration", type=float, default=30.0, metavar="S", help="how long, per CPU (default 30 s)")


def main(argv: list[str] | None = None) -> int:
    """``python -m canrig.tools.measure.stallprobe``: parse *argv* and probe; exit status 0."""
    p = argparse.ArgumentParser(prog="python -m canrig.tools.measure.stallprobe", description=__doc__.split("\n\n")[1])
    add_arguments(p)
    return run(p.parse_args(argv))


def run(args: argparse.Namespace) -> int:
    """Probe every CPU this process may use for ``args.duration`` s and print the gaps; returns 0."""
    cpus = sorted(os.sched_getaffinity(0))
    steal0 = _steal_ms()
    with get_context("fork").Pool(len(cpus)) as pool:
        results = pool.starmap(probe, [(c, args.duration) for c in cpus])
    steal = _steal_ms() - steal0
    print(f"gaps between 200 us sleeps under SCHED_FIFO 40, {args.duration:g} s per CPU:")
    for cpu, gaps in zip(cpus, results):
        gaps.sort()
        print(
            f"  cpu{cpu}: > 1 ms {len(gaps):4d}, > 3 ms {sum(g > 3e-3 for g in gaps):4d}, "
            f"largest {', '.join(f'{g * 1e3:.1f}' for g in gaps[-5:]) or '-'} ms"
        )
    print(f"  steal (/proc/stat, all CPUs): {steal:.0f} ms in {args.duration:g} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
