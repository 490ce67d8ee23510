"""``canrig memwatch``: the peak resident memory of a command and of every process it starts."""

from __future__ import annotations

import argparse

from canrig.tools.cli.common import UsageError

__all__ = ["add_subparser"]

DESCRIPTION = """\
Run COMMAND and, every 0.5 s, read VmHWM (the kernel's high-water mark of resident memory) of it
and of each of its descendants from /proc/PID/status; print each process's peak on standard
error when it ends (the last value read before a process exited: within 0.5 s of its end).
Exit status: the command's (2 without a command). Linux only. Also
`python -m canrig.tools.memwatch -- COMMAND...`.

  canrig memwatch -- canrig run --mode realtime --duration 5 --quiet
"""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "memwatch",
        help="peak resident memory of a command and its children",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("argv", nargs=argparse.REMAINDER, metavar="-- COMMAND ...", help="the command and its arguments")
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from canrig.tools.measure.memwatch import watch

    argv = list(args.argv)
    if argv[:1] == ["--"]:
        argv = argv[1:]
    if not argv:
        raise UsageError("memwatch: no command given (canrig memwatch -- COMMAND [ARGS...])")
    return watch(argv)
