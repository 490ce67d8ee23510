"""``python -m tools.busserver``: a python-can-remote server on 127.0.0.1 for one run.

It serves a python-can ``virtual`` channel to websocket clients (``interface="remote"``,
``channel="ws://127.0.0.1:PORT/"``), so several processes share one bus where the kernel has no
vcan. It binds 127.0.0.1 only, on the given port (0: a free one), prints the URL on its first
line of stdout once it listens, and serves until SIGINT/SIGTERM.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tools.busserver", description=__doc__.split("\n\n")[1])
    p.add_argument("--port", type=int, default=0, help="TCP port on 127.0.0.1 (default 0: any free port)")
    p.add_argument("--channel", default="canrig", help="name of the virtual channel served")
    p.add_argument("--sched-fifo", type=int, default=0, metavar="PRIO",
                   help="serve under SCHED_FIFO at this priority (1..99; 0 = off); threads inherit it")
    args = p.parse_args(argv)
    if args.sched_fifo:
        from dbc.rt import enter_sched_fifo

        refused = enter_sched_fifo(args.sched_fifo)
        if refused:
            print(f"warning: {refused}", file=sys.stderr)
    logging.getLogger("can_remote").setLevel(logging.WARNING)
    from can_remote import RemoteServer

    server = RemoteServer("127.0.0.1", args.port, channel=args.channel, interface="virtual")
    print(f"ws://127.0.0.1:{server.server_port}/", flush=True)
    stop = threading.Event()

    def _stop(*_: object) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.2}, daemon=True)
    thread.start()
    stop.wait()
    server.shutdown()
    server.server_close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
