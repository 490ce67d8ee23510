"""``canrig demo``: the main job, paper A's experiment (SEA, FIR-DF planner + RISE)."""

from __future__ import annotations

import argparse
from pathlib import Path

from tools.cli.run import run_and_report

__all__ = ["add_subparser"]

DESCRIPTION = """\
Run the SEA `rise-fir` experiment of paper A (Yin et al. 2018): bring the link from rest to
0.6 rad with the FIR-filtered motor trajectory tracked by RISE, 5 s at 1 kHz, controller and
rig on a python-can virtual bus. Prints the metrics table and where the run folder went.
"""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("demo", help="run the main experiment (SEA rise-fir, 5 s)", description=DESCRIPTION,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, metavar="DIR", help="run folder (default runs/sea-rise-fir-<UTC time>/)")
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    overrides = {"plant": "sea", "law": "rise-fir", "mode": "lockstep", "bus": "virtual",
                 "duration_s": 5.0, "rate_hz": 1000.0}
    return run_and_report(overrides, None, args.out, quiet=False)
