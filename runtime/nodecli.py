"""What the two nodes' own command lines share (``python -m canrig.firmware_py``,
``python -m canrig.rig_sim``): a one-line error and the bus from python-can's bus flags.

Both nodes take python-can's own bus arguments (:mod:`can.cli`: ``-i``, ``-c``, ``-b``,
``--bus-kwargs``; python-can's configuration where they are omitted) and report a bad
configuration or a bus that will not open in one line, ``PROG: error: ...``, with the error's exit
status (2 for both).
"""

from __future__ import annotations

import argparse
import sys

import can
from can import cli as can_cli

from canrig.runtime.errors import CanrigError

__all__ = ["error", "open_bus"]


def error(prog: str, exc: CanrigError) -> int:
    """Print *exc* as ``PROG: error: ...`` on standard error; returns its exit status."""
    print(f"{prog}: error: {exc}", file=sys.stderr)
    return exc.exit_code


def open_bus(args: argparse.Namespace, prog: str) -> can.BusABC | None:
    """The bus of the parsed bus flags *args*; ``None`` (a one-line error printed: exit status 2)
    when python-can cannot open it."""
    try:
        return can_cli.create_bus_from_namespace(args)
    except argparse.ArgumentError as exc:
        print(f"{prog}: error: cannot open the bus: {exc.__cause__ or exc}", file=sys.stderr)
        return None
