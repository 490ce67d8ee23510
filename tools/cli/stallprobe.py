"""``canrig stallprobe``: how often this machine takes a CPU away for milliseconds."""

from __future__ import annotations

import argparse

from canrig.tools.cli.common import add_tool_subparser

__all__ = ["add_subparser"]

DESCRIPTION = """\
One process per CPU this process may use, pinned to it under SCHED_FIFO (priority 40, above
every canrig process where it is allowed; normal scheduling otherwise), sleeps 200 us in a loop
and records every gap between two wake-ups longer than 1 ms. Prints, per CPU, the gaps over 1 ms
and over 3 ms and the five largest, and the steal time of /proc/stat (the hypervisor running
another guest). A 1 kHz loop that holds the last command for at most 2 ticks faults on any gap
over 3 ms on its path: run this before reading real-time figures. Exit status 0.
Also `python -m canrig.tools.stallprobe`.

  canrig stallprobe --duration 5
"""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    add_tool_subparser(
        subparsers,
        "stallprobe",
        "canrig.tools.measure.stallprobe",
        help="how often the machine takes a CPU away for milliseconds",
        description=DESCRIPTION,
    )
