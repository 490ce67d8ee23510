"""``python -m canrig.tools.bus.server``: a python-can-remote bus on 127.0.0.1 for one run.

It serves websocket clients of python-can-remote (``interface="remote"``,
``channel="ws://127.0.0.1:PORT/"``), so several processes share one bus where the kernel has no
vcan. ``--relay hub`` (default) is canrig's one-thread relay (:mod:`canrig.tools.bus.hub`);
``--relay can-remote`` is python-can-remote's own ``RemoteServer`` over a python-can ``virtual``
channel. It binds 127.0.0.1 only, on the given port (0: a free one), prints the URL on its first
line of stdout once it listens, and serves until SIGINT/SIGTERM.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
from pathlib import Path

__all__ = ["RELAYS", "add_arguments", "main", "run"]

#: ``hub``: canrig's relay; ``can-remote``: python-can-remote's RemoteServer.
RELAYS = ("hub", "can-remote")


def main(argv: list[str] | None = None) -> int:
    """``python -m canrig.tools.bus.server``: parse *argv* and serve until SIGINT/SIGTERM; exit status 0."""
    p = argparse.ArgumentParser(prog="python -m canrig.tools.bus.server", description=__doc__.split("\n\n")[1])
    add_arguments(p)
    return run(p.parse_args(argv))


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``canrig busserver`` (and of ``python -m canrig.tools.bus.server``)."""
    p.add_argument("--port", type=int, default=0, help="TCP port on 127.0.0.1 (default 0: any free port)")
    p.add_argument("--channel", default="canrig", help="name of the virtual channel served (can-remote)")
    p.add_argument(
        "--relay",
        choices=RELAYS,
        default="hub",
        help="hub: canrig's one-thread relay (default); can-remote: python-can-remote's RemoteServer",
    )
    p.add_argument(
        "--sched-fifo",
        type=int,
        default=0,
        metavar="PRIO",
        help="serve under SCHED_FIFO at this priority (1..99; 0 = off); threads inherit it",
    )
    p.add_argument("--cpu", type=int, action="append", metavar="N", help="run on these CPUs only (repeatable)")
    p.add_argument(
        "--hops", type=Path, metavar="FILE", help="(hub) mark each tick's SYNC and feedback frame; write them here"
    )


def run(args: argparse.Namespace) -> int:
    """Serve the bus of parsed *args* until SIGINT/SIGTERM (the URL first, on standard output)."""
    from canrig.runtime.rt import enter_sched_fifo, pin_cpus, quiet_gc

    for refused in (enter_sched_fifo(args.sched_fifo), pin_cpus(args.cpu)):
        if refused:
            print(f"warning: {refused}", file=sys.stderr)
    stop = threading.Event()

    def _stop(*_: object) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    if args.relay == "hub":
        return _serve_hub(args, stop)
    logging.getLogger("can_remote").setLevel(logging.WARNING)
    from can_remote import RemoteServer

    server = RemoteServer("127.0.0.1", args.port, channel=args.channel, interface="virtual")
    print(f"ws://127.0.0.1:{server.server_port}/", flush=True)
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.2}, daemon=True)
    quiet_gc()
    thread.start()
    stop.wait()
    server.shutdown()
    server.server_close()
    return 0


def _serve_hub(args: argparse.Namespace, stop: threading.Event) -> int:
    from canrig.dbc.codec import get_codec
    from canrig.runtime.hops import HopLog
    from canrig.runtime.rt import quiet_gc
    from canrig.tools.bus.hub import HUB_HOPS, Hub

    codec = get_codec()
    feedback = frozenset(
        mc.frame_id for name, mc in codec.by_name.items() if name.startswith(("ENCODERS_", "JOINT_POSITION_"))
    )
    hops = HopLog("hub", HUB_HOPS) if args.hops else None
    hub = Hub("127.0.0.1", args.port, hops=hops, sync_id=codec["SYNC"].frame_id, feedback_ids=feedback)
    print(hub.url, flush=True)
    quiet_gc()
    hub.serve(stop.is_set)
    if hops is not None:
        hops.write(args.hops)
    return 0


if __name__ == "__main__":
    sys.exit(main())
