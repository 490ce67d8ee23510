"""``canrig demo``: the main job, paper A's experiment (SEA, FIR-DF planner + RISE)."""

from __future__ import annotations

import argparse
from pathlib import Path

from tools.cli.run import run_and_report

__all__ = ["add_subparser"]

DESCRIPTION = """\
The main job: paper A's SEA experiment (Yin et al. 2018), bring the link from rest to 0.6 rad with
the FIR-filtered motor trajectory tracked by RISE, in real time at 1 kHz for 5 s. It starts a
python-can-remote bus server on 127.0.0.1 and the rig as its own process, runs the controller
against them with a progress display, prints the metrics table with the loop statistics, writes
the run folder, and stops every process it started (also on Ctrl-C, or when a child dies), with
the trace flushed. Exit status as `canrig run`.
"""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("demo", help="run the main experiment (SEA rise-fir, real time, 5 s)", description=DESCRIPTION,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, metavar="DIR", help="run folder (default runs/sea-rise-fir-<UTC time>/)")
    p.add_argument("--lockstep", action="store_true",
                   help="run the same experiment in lockstep on the in-process virtual bus instead")
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    if args.lockstep:
        overrides = {"mode": "lockstep", "rig": "inproc", "bus": "virtual"}
    else:
        overrides = {"mode": "realtime", "rig": "process", "bus": "remote"}
    overrides.update({"plant": "sea", "law": "rise-fir", "duration_s": 5.0, "rate_hz": 1000.0})
    return run_and_report(overrides, None, args.out, quiet=False)
