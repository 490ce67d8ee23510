"""``canrig report``: run every law of both papers and write ``report.md`` with the figures."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["add_subparser"]

DESCRIPTION = """\
Run every law on its plant in lockstep over the virtual CAN bus (paper A's six SEA controllers,
paper B's three arm laws, and the robustness sweep of the link frequency from -30 % to +50 %),
then write DIR/report.md with a metrics table per paper, the papers' figures as PNG files (paper A
Figs. 7, 8, 9, 11; paper B Figs. 2-7; the sweep) and, claim by claim, where the papers held in our
model and where they did not. Every run folder is kept under DIR/runs/. Takes a few minutes on
two cores.

Exit status: 0 report written, 1 a run faulted, 2 bad arguments.
"""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "report",
        help="run every law and write report.md with the papers' figures",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", type=Path, metavar="DIR", required=True, help="report folder (report.md, PNGs, runs/)")
    p.add_argument(
        "--workers",
        type=int,
        default=2,
        metavar="N",
        choices=range(1, 9),
        help="runs in parallel (default 2: this machine's cores)",
    )
    p.add_argument("--no-sweep", action="store_true", help="skip the robustness sweep (faster; no sweep figure)")
    p.add_argument(
        "--sweep-runs",
        type=int,
        default=0,
        metavar="N",
        help="also run the Monte Carlo sweep (canrig sweep) of rise-fir against rise-zvdd on N drawn SEA plants "
        "into DIR/montecarlo/ and add its table and figure to the report (default 0: none)",
    )
    p.add_argument("--sweep-seed", type=int, default=0, metavar="S", help="seed of that sweep (default 0)")
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from canrig.tools.report import ReportError, build_report  # late: keeps `canrig --help` fast

    try:
        path = build_report(
            args.out,
            workers=args.workers,
            sweep=not args.no_sweep,
            sweep_runs=args.sweep_runs,
            sweep_seed=args.sweep_seed,
        )
    except ReportError as exc:
        print(f"canrig: error: {exc}", file=sys.stderr)
        return 1
    print(f"report: {path}")
    return 0
