"""``canrig``: entry point and error handling.

Errors print one line (``canrig: error: ...``) unless ``--debug`` asks for the traceback.
Exit status: 0 success, 1 a run faulted or an unexpected error, 2 bad arguments or configuration.
"""

from __future__ import annotations

import argparse
import sys

from dbc.configfile import ConfigError
from dbc.errors import ContractError
from tools.cli import bench, demo, replay, report, rig, run
from tools.cli.common import UsageError

__all__ = ["main", "build_parser"]

SUBCOMMANDS = (run, rig, demo, report, replay, bench)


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
    try:
        return int(args.func(args))
    except (ConfigError, UsageError) as exc:
        if debug:
            raise
        print(f"canrig: error: {exc}", file=sys.stderr)
        return 2
    except ContractError as exc:
        if debug:
            raise
        print(f"canrig: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("canrig: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the one place that turns bugs into one line
        if debug:
            raise
        print(f"canrig: error: {type(exc).__name__}: {exc} (run with --debug for the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
