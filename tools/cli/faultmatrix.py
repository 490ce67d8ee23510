"""``canrig faultmatrix``: every injected fault, run once, and what the system did about it."""

from __future__ import annotations

import argparse

from canrig.tools.cli.common import add_tool_subparser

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
    add_tool_subparser(
        subparsers,
        "faultmatrix",
        "canrig.tools.measure.faultmatrix",
        help="run every injected fault and tabulate what the system did",
        description=DESCRIPTION,
    )
