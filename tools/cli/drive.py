"""``canrig drive``: talk to one drive, virtual or real, over any python-can bus.

``info`` (NMT state, identity, mode, statusword, errors, cycle period, PDO mappings), ``read
INDEX[:SUB]``, ``write INDEX[:SUB] VALUE`` and ``configure [--dry-run]`` (the run's bring-up, or
with ``--dry-run`` what it would write as a difference against what the drive holds).
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["add_subparser"]

DESCRIPTION = """\
Talk to one CiA 402 drive over any python-can bus, with canopen's master and the drive's EDS
(dbc/canrig-drive.eds). Bus arguments are python-can's own (-i/--interface, -c/--channel,
-b/--bitrate, --bus-kwargs ...). A refusal (SDO abort, no answer, a failed check) exits 2 with one
line naming the node, the object (index:sub and name), the value and the abort code.

  canrig drive info -i socketcan -c can0
  canrig drive read 0x6041 -i remote -c ws://127.0.0.1:54701/
  canrig drive write 0x1017 200 -i socketcan -c can0
  canrig drive configure --dry-run --rate 500 --mode realtime -i socketcan -c can0
"""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    from can import cli as can_cli

    p = subparsers.add_parser(
        "drive",
        help="inspect and configure one drive over the bus",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="drive_command", metavar="ACTION")
    sub.required = True

    def common(q: argparse.ArgumentParser) -> None:
        q.add_argument("--node", type=int, default=None, metavar="N", help="drive node id (default 1)")
        q.add_argument("--timeout", type=float, default=1.0, metavar="S", help="SDO response timeout (default 1 s)")
        q.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
        can_cli.add_bus_arguments(q)

    q = sub.add_parser("info", help="NMT state, identity, mode, statusword, errors, cycle period, PDO mappings")
    common(q)
    q = sub.add_parser("read", help="read one object (SDO upload)")
    q.add_argument("object", metavar="INDEX[:SUB]", help="e.g. 0x6041, 0x1018:01 (hexadecimal)")
    common(q)
    q = sub.add_parser("write", help="write one object (SDO download), then read it back")
    q.add_argument("object", metavar="INDEX[:SUB]", help="e.g. 0x1017 (hexadecimal)")
    q.add_argument("value", metavar="VALUE", help="integer (0x.. allowed), number, or text for a string object")
    common(q)
    q = sub.add_parser("configure", help="the run's bring-up: apply it, or --dry-run: show what would change")
    q.add_argument("--dry-run", action="store_true", help="only read and print the difference; write nothing")
    q.add_argument("--config", metavar="FILE", help="run configuration (as canrig run --config)")
    q.add_argument(
        "--plant", metavar="PLANT", help="plant, any of run.plant's (default: the configuration's, else sea)"
    )
    q.add_argument("--rate", type=float, metavar="HZ", help="control rate (default: the configuration's, else 1000)")
    q.add_argument("--mode", choices=("lockstep", "realtime"), help="run mode (default: the configuration's)")
    q.add_argument("--profile", choices=("canrig", "cia402"), help="bus profile (default: the configuration's)")
    common(q)
    p.set_defaults(func=_main)


def _bus(args: argparse.Namespace):
    from can import cli as can_cli

    from canrig.tools.drive.link import DriveError

    try:
        return can_cli.create_bus_from_namespace(args)
    except (argparse.ArgumentError, OSError, ValueError) as exc:  # python-can wraps what the interface raised
        raise DriveError(f"cannot open the bus: {getattr(exc, '__cause__', None) or exc}") from None


def _value(text: str, link, index: int, sub: int):
    from canopen.objectdictionary import FLOAT_TYPES, INTEGER_TYPES

    var = link.var(index, sub)
    if var is not None and var.data_type in INTEGER_TYPES:
        return int(text, 0)
    if var is not None and var.data_type in FLOAT_TYPES:
        return float(text)
    return text


def _main(args: argparse.Namespace) -> int:
    from canrig.dbc.drive_od import describe, parse_object
    from canrig.tools.cli.common import UsageError
    from canrig.tools.drive.link import open_link
    from canrig.tools.drive.report import info_lines, value_text

    node = args.node or 1
    ref = None
    if args.drive_command in ("read", "write"):
        try:
            ref = parse_object(args.object)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    if args.drive_command == "configure":
        return _configure(args)
    with open_link(_bus(args), node, args.timeout) as link:
        if ref is None:  # info
            print("\n".join(info_lines(link, min(args.timeout, 0.5))))
        elif args.drive_command == "read":
            value = link.read(ref.index, ref.subindex)
            print(
                f"node {node}: {describe(ref.index, ref.subindex)} = {value_text(link, ref.index, ref.subindex, value)}"
            )
        else:
            try:
                value = _value(args.value, link, ref.index, ref.subindex)
            except ValueError:
                raise UsageError(f"{args.value!r}: not a value of {describe(ref.index, ref.subindex)}") from None
            link.write(ref.index, ref.subindex, value)
            back = link.read(ref.index, ref.subindex)
            print(
                f"node {node}: {describe(ref.index, ref.subindex)} = {value_text(link, ref.index, ref.subindex, back)}"
                " (written, read back)"
            )
    return 0


def _configure(args: argparse.Namespace) -> int:
    from canrig.firmware_py.bringup import plan
    from canrig.firmware_py.config import build_app
    from canrig.tools.drive.link import open_link
    from canrig.tools.drive.report import configure
    from canrig.tools.run.config import resolve

    overrides = {"plant": args.plant, "rate_hz": args.rate, "mode": args.mode, "profile": args.profile}
    if args.mode == "realtime":
        overrides.setdefault("rig", "inproc")
    resolved = resolve(args.config, overrides)
    app = build_app(resolved.controller)
    limits = {j.node: j.torque_limit_nm for j in app.joints}
    nodes = [args.node] if args.node else list(app.node_ids)
    status = 0
    for n in nodes:
        steps = plan(
            resolved.controller.bringup,
            n,
            rate_hz=resolved.run.rate_hz,
            lockstep=resolved.run.mode == "lockstep",
            torque_limit_nm=limits.get(n, limits[min(limits)]),
            controller_heartbeat_every=resolved.controller.controller.heartbeat_every,
        )
        with open_link(_bus(args), n, args.timeout) as link:
            print("\n".join(configure(link, steps, args.dry_run)))
            sys.stdout.flush()
    return status
