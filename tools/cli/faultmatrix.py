"""``canrig faultmatrix``: every injected fault, run once, and what the system did about it."""

from __future__ import annotations

import argparse

__all__ = ["add_subparser"]

DESCRIPTION = """\
Run one lockstep SEA rise-fir run per fault of the matrix (each with one --fault spec of
`canrig run`: dropped, corrupted, duplicated, reordered, delayed feedback, implausible encoder
spikes, a stuck encoder, bursts; on the controller's side dropped and corrupted commands and
lost SYNCs) in a temporary folder, and print a Markdown table: per fault the expected and the
actual outcome (tolerated and counted, or detected and brought to a safe stop), the ticks the
detection took, the frames the injector affected against the frames the receivers counted (they
must reconcile), and the peak torque against the limit. Exit status 0 if every case ended as
expected, else 1. The tests run the same cases (tests/test_fault_matrix.py). Also
`python -m canrig.tools.faultmatrix`.

  canrig faultmatrix
  canrig faultmatrix --fault drop=0.01@ENCODERS_1 --duration 1
"""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    from canrig.tools.measure.faultmatrix import add_arguments

    p = subparsers.add_parser(
        "faultmatrix",
        help="run every injected fault and tabulate what the system did",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_arguments(p)
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from canrig.tools.measure.faultmatrix import run

    return run(args)
