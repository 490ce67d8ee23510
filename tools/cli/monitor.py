"""``canrig monitor``: watch a running loop on any python-can bus, as a listener that never sends."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from canrig.tools.cli.common import UsageError, positive_float

__all__ = ["add_subparser", "build_options", "open_monitor_bus"]

DESCRIPTION = """\
Join a bus as a listener (it never sends a frame) and show what goes on, decoded through the DBC:
link and motor positions, the torque demand the controller sends (TORQUE_COMMAND target_torque)
and the torque the drive reports (STATUS actual_torque), power states, loop lateness from the SYNC
timing (intervals between SYNCs against the nominal period: --rate, else the median of the first
50), and faults and EMCYs as they happen.

  canrig monitor --url ws://127.0.0.1:54701/        a python-can-remote server (canrig's --bus remote)
  canrig monitor -i socketcan -c vcan0               any python-can bus
  canrig run --mode realtime --monitor               the run opens it on its own bus

Views: a live plot (matplotlib animation) where a display exists, else a terminal view (rich);
--plain prints a status line every --every seconds and every event as a line (for logs and
non-interactive use). --record FILE keeps everything it received as a trace, the format by the
suffix as canrig run --trace (.log, .asc, .blf, .csv, .log.gz, ...).

It stops after --duration, when the bus has been quiet for --idle-exit seconds after the first
frame (default 5 s with --plain or when stdout is not a terminal, else never), or on Ctrl-C
(exit 130; the record file is complete).
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The monitor's flags (shared by ``canrig monitor`` and ``python -m canrig.tools.monitor``)."""
    from canrig.tools.monitor.listen import VIEWS

    p.add_argument("-i", "--interface", metavar="INTERFACE", help="python-can interface, e.g. socketcan, remote")
    p.add_argument("-c", "--channel", metavar="CHANNEL", help="python-can channel, e.g. vcan0, ws://127.0.0.1:PORT/")
    p.add_argument("-b", "--bitrate", type=int, metavar="BITRATE", help="bit rate")
    p.add_argument("--url", metavar="WS_URL", help="a python-can-remote server (same as -i remote -c WS_URL)")
    p.add_argument("--record", type=Path, metavar="FILE", help="keep what was received as a trace (format by suffix)")
    p.add_argument("--view", choices=VIEWS, default="auto", help="auto (default): plot with a display, else terminal")
    p.add_argument("--plain", action="store_true", help="plain text lines (same as --view plain)")
    p.add_argument("--duration", type=positive_float, metavar="S", help="stop after S seconds")
    p.add_argument("--idle-exit", type=positive_float, metavar="S", help="stop when the bus is quiet for S seconds")
    p.add_argument(
        "--rate", type=positive_float, metavar="HZ", help="nominal SYNC rate (default: from the first SYNCs)"
    )
    p.add_argument("--config", type=Path, metavar="FILE", help="configuration (TOML): encoder counts per turn, rate")
    p.add_argument("--every", type=positive_float, default=1.0, metavar="S", help="refresh period (default 1 s)")
    p.add_argument("--ready-file", type=Path, help=argparse.SUPPRESS)  # touched once the bus is open


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "monitor",
        help="watch a running loop live on any python-can bus (listen only)",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_arguments(p)
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    p.set_defaults(func=_main)


def build_options(args: argparse.Namespace):  # -> MonitorOptions
    """:class:`MonitorOptions` from the parsed flags.

    :raises UsageError: for a record file without a trace suffix.
    """
    from canrig.tools.monitor.listen import MonitorOptions
    from canrig.tools.trace.recorder import trace_format

    if args.record is not None:
        try:
            trace_format(args.record)
        except ValueError as exc:
            raise UsageError(f"--record: {exc}") from None
    view = "plain" if args.plain else args.view
    rate = args.rate
    counts = (400_000, 65_536)
    if args.config is not None:
        from canrig.tools.run.config import resolve

        r = resolve(args.config)
        task = r.controller.task
        if hasattr(task, "motor_counts_per_rev"):  # motor and link encoders (the SEA's feedback kind)
            counts = (task.motor_counts_per_rev, task.link_counts_per_rev)
        rate = rate or r.run.rate_hz
    idle = args.idle_exit
    if idle is None and (view == "plain" or not sys.stdout.isatty()):
        idle = 5.0
    return MonitorOptions(
        view=view,
        record=args.record,
        duration_s=args.duration,
        idle_exit_s=idle,
        rate_hz=rate,
        counts_per_rev=counts,
        every_s=args.every,
    )


def open_monitor_bus(args: argparse.Namespace):  # -> can.BusABC
    """The bus of ``--url`` or ``-i/-c/-b``."""
    from canrig.tools.bus.specs import BusSpec

    if args.url and (args.interface or args.channel):
        raise UsageError("give either --url or -i/-c, not both")
    spec = (
        BusSpec("external", "remote", args.url)
        if args.url
        else BusSpec("external", args.interface or "", args.channel or "", args.bitrate or 0)
    )
    try:
        return spec.open()
    except OSError as exc:
        raise UsageError(str(exc)) from None


def _main(args: argparse.Namespace) -> int:
    from canrig.tools.monitor.listen import run_monitor

    opts = build_options(args)
    bus = open_monitor_bus(args)
    if args.ready_file is not None:
        args.ready_file.touch()
    code, _state = run_monitor(bus, opts)
    return code
