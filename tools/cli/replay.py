"""``canrig replay``: does the controller still do exactly what it did when the trace was recorded?"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from canrig.tools.cli.common import Progress, UsageError

__all__ = ["add_subparser"]

DESCRIPTION = """\
Replay a bus trace into a freshly built controller and compare, byte for byte, every frame the
controller sends (NMT, SDO, controlwords, SYNC, torque commands, heartbeats) with the recorded ones.

The controller is rebuilt from the config.toml beside the trace (or TRACE-STEM.toml beside it, or
--config) and runs in the real firmware loop of the run's mode (lockstep, or real time on a
scheduler fed from the trace, so skipped and held ticks replay); it is fed the recorded drive
frames in the order the controller saw them. Which frames are the controller's comes from the
DBC's transmitters, so traces of other tools replay too: candump -l, python -m can.logger (.log,
.asc, .blf, .csv, .trc; text formats also gzip-compressed as .gz), with or without direction
marks, with other nodes on the bus (ids the DBC does not know are counted and not fed). The
report ends with what the replay assumed about the trace.

  canrig replay runs/X/trace.log                      # the run's config.toml beside it
  canrig replay bench.log --config bench.toml         # a trace of another tool
  canrig replay --all tests/traces                    # a suite: one line per trace

With --rig, the other side is checked instead: the rig (the real RigNode, rebuilt from the same
configuration, in-process and in lockstep) is driven by the recorded controller frames, and every
frame it answers with is compared byte for byte with the recorded rig frame; a divergence names
the frame, the tick and every signal that differs (recorded and produced values), so a change of
the physics says where the plant's answer first moved.

Exit status: 0 identical (prints how many ticks and frames were compared), 1 the controller
diverged (prints the first divergence: tick, time, message, whether in timing or in values,
recorded and produced bytes and their signals; --all-divergences: every divergence), 2 the trace
cannot be read (file, line and what is wrong) or the configuration is missing or invalid, 130
interrupted. With --all DIR: 0 only if every trace is identical, else the worst of them.
"""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "replay",
        help="replay a trace (or a folder of traces) into the controller and compare its frames",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("trace", type=Path, metavar="TRACE", nargs="?", help="the recorded trace, e.g. runs/X/trace.log")
    p.add_argument(
        "--config",
        type=Path,
        metavar="FILE",
        help="configuration to rebuild the controller from (default: STEM.toml or config.toml beside TRACE)",
    )
    p.add_argument(
        "--all",
        type=Path,
        metavar="DIR",
        dest="suite",
        help="replay every trace under DIR (each with its configuration), one line per trace; "
        "exit 0 only if every one is identical",
    )
    p.add_argument(
        "--all-divergences",
        action="store_true",
        help="report every divergence, not only the first (formerly --all)",
    )
    p.add_argument(
        "--rig",
        action="store_true",
        help="replay the rig instead of the controller: drive the rig alone with the recorded controller "
        "frames and compare its frames",
    )
    p.add_argument("--json", action="store_true", help="print the report as JSON (with --all: one object per trace)")
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from canrig.tools.replay import ReplaySetupError, TraceError, format_report, replay_trace, report_json

    if args.suite is not None:
        if args.trace is not None:
            raise UsageError(f"--all {args.suite} replays a folder: give it without TRACE ({args.trace})")
        if args.all_divergences:
            raise UsageError("--all-divergences is for one trace, not with --all DIR")
        if args.rig:
            raise UsageError("--rig replays one trace, not with --all DIR")
        return _suite(args)
    if args.trace is None:
        raise UsageError("give a TRACE to replay, or --all DIR")
    if args.rig:
        return _main_rig(args)
    progress = Progress(f"replay {args.trace.name}", enabled=sys.stderr.isatty())
    try:
        report = replay_trace(args.trace, args.config, all_divergences=args.all_divergences, progress=progress)
    except (TraceError, ReplaySetupError) as exc:
        progress.close()
        if args.json:
            print(json.dumps({"trace": str(args.trace), "result": "unreadable", "exit_code": 2, "error": str(exc)}))
        raise UsageError(str(exc)) from None
    progress.close()
    if args.json:
        print(json.dumps(report_json(report), indent=2))
    else:
        print(format_report(report))
    return report.exit_code


def _suite(args: argparse.Namespace) -> int:
    from canrig.tools.replay import report_json
    from canrig.tools.replay.suite import SuiteLine, run_suite

    root: Path = args.suite

    def show(line: SuiteLine) -> None:
        if not args.json:
            print(line.text(root), flush=True)

    lines = run_suite(root, config=args.config, on_line=show)
    if args.json:
        docs = [
            report_json(x.report)
            if x.report is not None
            else {"trace": str(x.trace), "result": "unreadable", "exit_code": 2, "error": x.error}
            for x in lines
        ]
        print(json.dumps(docs, indent=2))
    codes = [x.exit_code for x in lines]
    identical = codes.count(0)
    print(f"{identical} of {len(lines)} traces identical", file=sys.stderr if args.json else sys.stdout)
    return max(codes, key=lambda c: _WORST.get(c, 0))


#: How bad each exit status is, for the worst of a suite: ambiguous below diverged below unreadable.
_WORST = {0: 0, 3: 1, 1: 2, 2: 3, 130: 4}


def _main_rig(args: argparse.Namespace) -> int:
    from canrig.tools.replay import ReplaySetupError, TraceError
    from canrig.tools.replay.rig import format_rig_report, replay_rig, rig_report_json

    try:
        report = replay_rig(args.trace, args.config, all_divergences=args.all_divergences)
    except (TraceError, ReplaySetupError) as exc:
        if args.json:
            print(json.dumps({"trace": str(args.trace), "result": "unreadable", "exit_code": 2, "error": str(exc)}))
        raise UsageError(str(exc)) from None
    print(json.dumps(rig_report_json(report), indent=2) if args.json else format_rig_report(report))
    return report.exit_code
