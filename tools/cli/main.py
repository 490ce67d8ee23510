"""``canrig``: entry point and error handling.

Errors print one line (``canrig: error: ...``) unless ``--debug`` asks for the traceback.
Exit status: 0 success, 1 a run faulted or an unexpected error, 2 bad arguments or configuration.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from types import ModuleType

from canrig.runtime.errors import CanrigError

__all__ = ["SUBCOMMANDS", "build_parser", "main"]

#: Each subcommand and the module of ``canrig.tools.cli`` that defines it, in ``--help``'s order.
#: Only the module of the subcommand named is imported (``--help`` imports them all): ``canrig rig``
#: starts without importing the run's, the sweep's or the identification's stacks.
SUBCOMMANDS: dict[str, str] = {
    "run": "run",
    "rig": "rig",
    "drive": "drive",
    "demo": "demo",
    "report": "report",
    "replay": "replay",
    "bench": "bench",
    "identify": "identify",
    "monitor": "monitor",
    "hops": "hops",
    "sweep": "sweep",
    "compare": "compare",
    "faultmatrix": "faultmatrix",
    "stallprobe": "stallprobe",
    "busserver": "busserver",
    "memwatch": "memwatch",
    "check-law": "check_law",
    "new": "new",
}


def _module(command: str) -> ModuleType:
    return importlib.import_module(f"canrig.tools.cli.{SUBCOMMANDS[command]}")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The ``canrig`` parser: every subcommand, or only *only* (a key of :data:`SUBCOMMANDS`)."""
    parser = argparse.ArgumentParser(
        prog="canrig",
        description="A robot-joint controller written like firmware, over CAN (python-can), "
        "against a virtual drive/encoder/physics rig.",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(title="subcommands", dest="command", metavar="SUBCOMMAND")
    sub.required = True
    for command in [only] if only is not None else SUBCOMMANDS:
        _module(command).add_subparser(sub)
    return parser


def _named(argv: list[str]) -> str | None:
    """The subcommand *argv* names, when it is one (else ``None``: the whole parser, which explains)."""
    first = next((a for a in argv if a != "--debug"), None)
    return first if first in SUBCOMMANDS else None


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(_named(argv))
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
