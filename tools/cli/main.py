"""``canrig``: entry point and error handling.

Errors print one line (``canrig: error: ...``) unless ``--debug`` asks for the traceback.
Exit status: 0 success, 1 a run faulted or an unexpected error, 2 bad arguments or configuration.
"""

from __future__ import annotations

import argparse
import logging
import sys

from canrig.runtime.errors import CanrigError
from canrig.tools.cli import (
    bench,
    busserver,
    check_law,
    compare,
    demo,
    drive,
    faultmatrix,
    hops,
    identify,
    memwatch,
    monitor,
    new,
    replay,
    report,
    rig,
    run,
    stallprobe,
    sweep,
)

__all__ = ["build_parser", "main"]

SUBCOMMANDS = (
    run,
    rig,
    drive,
    demo,
    report,
    replay,
    bench,
    identify,
    monitor,
    hops,
    sweep,
    compare,
    faultmatrix,
    stallprobe,
    busserver,
    memwatch,
    check_law,
    new,
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="canrig",
        description="A robot-joint controller written like firmware, over CAN (python-can), "
        "against a virtual drive/encoder/physics rig.",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(title="subcommands", dest="command", metavar="SUBCOMMAND")
    sub.required = True
    for module in SUBCOMMANDS:
        module.add_subparser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = getattr(args, "debug", False)
    if not debug:
        # canopen logs an SDO abort it sends as an error; the refusal line names it already
        quiet = logging.getLogger("canopen")
        if not any(isinstance(h, logging.NullHandler) for h in quiet.handlers):
            quiet.addHandler(logging.NullHandler())
    try:
        return int(args.func(args))
    except CanrigError as exc:  # every error raised on purpose: one line, its own exit status
        if debug:
            raise
        print(f"canrig: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("canrig: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if debug:
            raise
        print(f"canrig: error: {type(exc).__name__}: {exc} (run with --debug for the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
