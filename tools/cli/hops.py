"""``canrig hops``: a real-time run with every hop of every tick marked, and the hop table."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from canrig.tools.cli.common import Progress, positive_float
from canrig.tools.cli.run import add_process_arguments

__all__ = ["add_subparser"]

DESCRIPTION = """\
Run the controller in real time against the rig as its own process over the loopback bus
(python-can-remote protocol, --relay hub by default), with every tick's path marked in all three
processes on one clock (CLOCK_MONOTONIC): the controller woken for the deadline, SYNC sent, the bus
server relaying it, the rig receiving it, physics done, frames built and sent, the server relaying
the feedback frame, the controller decoding it, the command sent. Prints the hop table (p50,
p99, p99.9, max of each hop in us over the ticks that have both marks), the run's metrics, and
writes DIR/hops.json beside the usual run folder. With --relay can-remote (python-can-remote's own
server, which is not marked) the server's hops are one row each way.

The numbers are wall time on this machine: run it on a quiet machine to see the software, on a
loaded one to see the machine.
"""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "hops",
        help="real-time run with the round trip measured hop by hop",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--duration", type=positive_float, default=10.0, metavar="S", help="run length (default 10 s)")
    p.add_argument("--rate", type=positive_float, metavar="HZ", help="control and SYNC rate (default 1000)")
    p.add_argument("--plant", help="plant (default sea)")
    p.add_argument("--law", help="law (default the plant's first)")
    p.add_argument("--config", type=Path, metavar="FILE", help="configuration file (TOML)")
    p.add_argument("--out", type=Path, metavar="DIR", help="run folder (default runs/hops-<UTC time>/)")
    add_process_arguments(p)
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from canrig.tools.cli.common import format_metrics
    from canrig.tools.measure.hops import hop_table, load_marks, summarise, write_json
    from canrig.tools.run import session
    from canrig.tools.run.config import resolve
    from canrig.tools.run.folder import default_run_dir

    overrides = {
        "plant": args.plant,
        "law": args.law,
        "mode": "realtime",
        "rig": "process",
        "bus": "remote",
        "duration_s": args.duration,
        "rate_hz": args.rate,
    }
    resolved = resolve(args.config, overrides)
    out_dir = args.out if args.out is not None else default_run_dir("hops", resolved.run.law)
    options = session.RunOptions(relay=args.relay, hops=True, cpus=args.cpus)
    progress = Progress(f"hops {resolved.run.plant}/{resolved.run.law}")
    try:
        outcome = session.run(resolved, out_dir, progress=progress, options=options)
    finally:
        progress.close()
    summary = summarise(load_marks(out_dir, session.HOP_FILES))
    summary["run"] = {
        "relay": args.relay,
        "cpus": {k: list(v) for k, v in args.cpus.items()},
        "ticks": outcome.metrics["ticks"],
        "ticks_planned": outcome.metrics["ticks_planned"],
        "deadline_misses": outcome.metrics["deadline_misses"],
        "completed": outcome.metrics["completed"],
        "faults": outcome.metrics["faults"],
    }
    write_json(summary, out_dir / "hops.json")
    print(format_metrics(outcome.metrics))
    print()
    print(f"hops of {resolved.run.plant}/{resolved.run.law} at {resolved.run.rate_hz:g} Hz, relay {args.relay} (us):")
    print(hop_table(summary))
    print(f"run folder: {out_dir} (hops.json)")
    if outcome.result.faulted:
        print(
            "canrig: the run faulted: "
            + "; ".join(f"{f['reason']}: {f.get('detail', '')}" for f in outcome.metrics["faults"]),
            file=sys.stderr,
        )
    return outcome.exit_code
