"""``python -m canrig.tools.monitor``: the same as ``canrig monitor`` (what ``canrig run --monitor``
starts as a child process on a remote bus)."""

from __future__ import annotations

import argparse
import sys

from canrig.tools.cli.common import UsageError
from canrig.tools.cli.monitor import DESCRIPTION, add_arguments, build_options, open_monitor_bus
from canrig.tools.monitor.listen import run_monitor


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m canrig.tools.monitor",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_arguments(p)
    args = p.parse_args(argv)
    try:
        opts = build_options(args)
        bus = open_monitor_bus(args)
        if args.ready_file is not None:
            args.ready_file.touch()
    except UsageError as exc:
        print(f"canrig monitor: error: {exc}", file=sys.stderr)
        return 2
    try:
        code, _state = run_monitor(bus, opts)
    except KeyboardInterrupt:
        return 130
    return code


if __name__ == "__main__":
    sys.exit(main())
