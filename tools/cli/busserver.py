"""``canrig busserver``: a python-can-remote bus on 127.0.0.1 that several processes share."""

from __future__ import annotations

import argparse

from canrig.tools.cli.common import add_tool_subparser

__all__ = ["add_subparser"]

DESCRIPTION = """\
Serve a CAN bus to websocket clients of python-can-remote (interface "remote", channel
ws://127.0.0.1:PORT/), so that a controller, a rig and loggers in separate processes share one
bus where the kernel has no vcan. --relay hub (default) is canrig's one-thread relay;
--relay can-remote is python-can-remote's own RemoteServer over a python-can virtual channel.
It binds 127.0.0.1 only, on --port (0: any free port), prints the URL as the first line of its
standard output once it listens, and serves until SIGINT/SIGTERM (exit status 0).
`canrig run --bus remote` starts one for its run; this starts one for processes you start.
Also `python -m canrig.tools.busserver`.

  canrig busserver --port 54701 &
  canrig rig -i remote -c ws://127.0.0.1:54701/ &
  canrig run --rig none -i remote -c ws://127.0.0.1:54701/
"""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    add_tool_subparser(
        subparsers,
        "busserver",
        "canrig.tools.bus.server",
        help="serve a python-can-remote bus on 127.0.0.1",
        description=DESCRIPTION,
    )
