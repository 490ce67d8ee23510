"""``canrig demo``: the main job, paper A's experiment (SEA, FIR-DF planner + RISE)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from canrig.tools.cli.run import run_and_report

__all__ = ["add_subparser"]

DESCRIPTION = """\
Specific to paper A (its SEA and its proposed law; `canrig run --law` runs any other law).
The main job: paper A's SEA experiment (Yin et al. 2018), bring the link from rest to 0.6 rad with
the FIR-filtered motor trajectory tracked by RISE, in real time at 1 kHz for 5 s. It starts a
python-can-remote bus server on 127.0.0.1 and the rig as its own process, runs the controller
against them with a progress display, prints the metrics table with the loop statistics, writes
the run folder, and stops every process it started (also on Ctrl-C, or when a child dies), with
the trace flushed. Exit status as `canrig run`.

Real time needs a machine that keeps 1 kHz: on a shared or virtual one, a CPU taken away for 3 ms
loses three feedback frames in a row and the run stops safely (feedback_lost, or the drive's
SYNC-loss watchdog). When the real-time run ends on a fault after missed deadlines, the demo says
so, keeps that run folder, and runs the same experiment in lockstep (<out>-lockstep), whose exit
status it then returns: the experiment is shown, and the machine's timing is reported, not hidden.
--realtime-only returns the real-time run's status instead.
"""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "demo",
        help="run the main experiment (SEA rise-fir, real time, 5 s)",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", type=Path, metavar="DIR", help="run folder (default runs/sea-rise-fir-<UTC time>/)")
    p.add_argument(
        "--lockstep",
        action="store_true",
        help="run the same experiment in lockstep on the in-process direct bus instead",
    )
    p.add_argument(
        "--realtime-only",
        action="store_true",
        help="no lockstep run after a real-time run that a stalled machine ended; its exit status",
    )
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    p.set_defaults(func=_main)


EXPERIMENT: dict[str, object] = {"plant": "sea", "law": "rise-fir", "duration_s": 5.0, "rate_hz": 1000.0}
LOCKSTEP: dict[str, object] = {"mode": "lockstep", "rig": "inproc", "bus": "direct"}
REALTIME: dict[str, object] = {"mode": "realtime", "rig": "process", "bus": "remote"}


def _main(args: argparse.Namespace) -> int:
    if args.lockstep:
        return run_and_report({**LOCKSTEP, **EXPERIMENT}, None, args.out, quiet=False)
    from canrig.tools.run.folder import default_run_dir  # imported late (matplotlib): keeps `canrig --help` fast

    out = args.out if args.out is not None else default_run_dir("sea", "rise-fir")
    code = run_and_report({**REALTIME, **EXPERIMENT}, None, out, quiet=False)
    stalled = _stalled(out / "metrics.json")
    if code != 1 or stalled is None or args.realtime_only:
        return code
    print(
        f"\ncanrig demo: this machine did not keep 1 kHz real time ({stalled}); the run stopped safely, "
        f"its folder is {out}. The same experiment in lockstep follows (real time: docs/timing.md).\n",
        file=sys.stderr,
        flush=True,
    )
    return run_and_report({**LOCKSTEP, **EXPERIMENT}, None, out.with_name(out.name + "-lockstep"), quiet=False)


def _stalled(metrics: Path) -> str | None:
    """How a real-time run that faulted after missed deadlines went, or ``None`` (no such run)."""
    try:
        m = json.loads(metrics.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not m.get("faults") or not m.get("deadline_misses"):
        return None
    late = (m.get("loop") or {}).get("lateness_us", {}).get("max")
    worst = f", lateness up to {late / 1000:.1f} ms" if late else ""
    reason = m["faults"][0].get("reason", "a fault")
    return f"{m['deadline_misses']} deadline misses in {m.get('ticks', 0)} ticks{worst}, then {reason}"
