"""``canrig rig``: the rig (drive, encoders, physics) as its own process — same as ``python -m canrig.rig_sim``."""

from __future__ import annotations

import argparse

__all__ = ["add_subparser"]

DESCRIPTION = """\
Serve the virtual rig as a CAN node on any python-can bus until SIGINT/SIGTERM, then exit 0 and
write DIR/rig-metrics.json (frames, rejections, physics steps, late and missing commands).
The drives are configured by their master over the bus (SDO in PRE-OPERATIONAL): the cycle
period 0x1006 the physics integrates per SYNC, the heartbeats, the mode, the PDO mappings, and
whether the master runs in lockstep. Physics advances only on SYNC. With --rate the drives refuse
a master that configures another cycle period. Bus arguments are python-can's own
(-i/--interface, -c/--channel, -b/--bitrate, --bus-kwargs ...; python-can's configuration files
apply when they are omitted).

The plant is canrig's own (sea, arm2) or a plug-in: a class in a file (--plant FILE.py:CLASS),
in an importable module (--plant module:CLASS) or registered by an installed package in the
entry-point group canrig.plants (--plant NAME). Its parameters are the table [rig.plant] of
--config; its drives report the SEA's or the arm's feedback frames (docs/design.md, "Plant
plug-ins"). A spec that names no usable plant exits 2 with one line saying why.

  canrig rig -i remote -c ws://127.0.0.1:54701/ --out /tmp/rig
  canrig rig --plant arm2 -i socketcan -c vcan0
  canrig rig --plant examples/pendulum.py:Pendulum --config pendulum.toml -i remote -c ws://127.0.0.1:54701/
"""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    from canrig.rig_sim.cli import build_parser

    parent = build_parser("canrig rig", add_help=False)
    p = subparsers.add_parser(
        "rig",
        help="run the rig as its own process on a CAN bus",
        description=DESCRIPTION,
        parents=[parent],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    p.set_defaults(func=_main, _rig_parser=p)


def _main(args: argparse.Namespace) -> int:
    from canrig.rig_sim.cli import run_from_namespace

    return run_from_namespace(args, prog="canrig rig")
