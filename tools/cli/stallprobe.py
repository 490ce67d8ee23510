"""``canrig stallprobe``: how often this machine takes a CPU away for milliseconds."""

from __future__ import annotations

import argparse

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
    from canrig.tools.measure.stallprobe import add_arguments

    p = subparsers.add_parser(
        "stallprobe",
        help="how often the machine takes a CPU away for milliseconds",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_arguments(p)
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from canrig.tools.measure.stallprobe import run

    return run(args)
