"""``canrig replay``: does the controller still do exactly what it did when the trace was recorded?"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from tools.cli.common import UsageError

__all__ = ["add_subparser"]

DESCRIPTION = """\
Replay a bus trace into a freshly built controller and compare, byte for byte, every frame the
controller sends (NMT, controlwords, SYNC, torque commands, heartbeats) with the recorded ones.

The controller is rebuilt from the config.toml beside the trace (or --config) and runs in the real
firmware loop; it is fed the recorded rig frames in their recorded order. Which frames are the
controller's comes from the DBC, so traces of other tools replay too: candump -l, python -m
can.logger (.log, .asc, .blf, .csv, .trc; text formats also gzip-compressed as .gz).

Exit status: 0 identical (prints how many ticks and frames were compared), 1 the controller
diverged (prints the first divergence: tick, time, message, recorded and produced bytes and their
signals; --all: every divergence), 2 the trace cannot be read (file, line and what is wrong) or
the configuration is missing or invalid, 130 interrupted.
"""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("replay", help="replay a trace into the controller and compare its frames",
                              description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("trace", type=Path, metavar="TRACE", help="the recorded trace, e.g. runs/X/trace.log")
    p.add_argument("--config", type=Path, metavar="FILE",
                   help="configuration to rebuild the controller from (default: config.toml beside TRACE)")
    p.add_argument("--all", action="store_true", dest="all_divergences",
                   help="report every divergence, not only the first")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from tools.replay import ReplaySetupError, TraceError, format_report, replay_trace, report_json

    try:
        report = replay_trace(args.trace, args.config, all_divergences=args.all_divergences)
    except (TraceError, ReplaySetupError) as exc:
        if args.json:
            print(json.dumps({"trace": str(args.trace), "result": "unreadable", "exit_code": 2, "error": str(exc)}))
        raise UsageError(str(exc)) from None
    if args.json:
        print(json.dumps(report_json(report), indent=2))
    else:
        print(format_report(report))
    return report.exit_code
