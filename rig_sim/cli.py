"""``python -m canrig.rig_sim``: the rig as its own process on any python-can bus.

Runs until SIGINT or SIGTERM, then exits 0 and writes ``DIR/rig-metrics.json`` (frames,
rejections, physics steps, late commands). Bus arguments are python-can's own (``can.cli``).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys
import threading
from pathlib import Path

from can import cli as can_cli

from canrig.rig_sim.config import rig_setup_from_doc
from canrig.rig_sim.onbus import RigOnBus
from canrig.rig_sim.plants import plant_names
from canrig.rig_sim.service import RIG_HOPS, BusLost
from canrig.runtime.configfile import read_toml
from canrig.runtime.errors import CanrigError
from canrig.runtime.hops import HopLog
from canrig.runtime.nodecli import error, open_bus
from canrig.runtime.rt import enter_sched_fifo, pin_cpus, quiet_gc

__all__ = ["build_parser", "main", "run_from_namespace"]


def build_parser(prog: str = "python -m canrig.rig_sim", add_help: bool = True) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=prog,
        add_help=add_help,
        description="The virtual rig (drive, encoders, physics) as a CAN node. Its drives are configured by "
        "the master over SDO (cycle period, heartbeats, mode, PDO mappings; see docs/hardware.md). Physics "
        "advances only on SYNC, by the configured cycle period; runs until SIGINT/SIGTERM, then writes "
        "DIR/rig-metrics.json.",
    )
    p.add_argument(
        "--plant",
        metavar="SPEC",
        help="plant to simulate: a registered name (" + ", ".join(plant_names()) + "; entry-point group "
        "canrig.plants), FILE.py:CLASS or module:CLASS (a plug-in: docs/design.md, 'Plant plug-ins'; its "
        "parameters are the table [rig.plant]). Default: run.plant of --config, else sea",
    )
    p.add_argument(
        "--config", type=Path, metavar="FILE", help="configuration file (reads [run] rate/seed/plant and [rig*])"
    )
    p.add_argument(
        "--rate",
        type=float,
        metavar="HZ",
        help="only accept this SYNC rate: the drives refuse a master that writes another cycle period "
        "0x1006 (SDO abort 0x06090030). Without it the rig integrates whatever period the master configures",
    )
    p.add_argument("--seed", type=int, metavar="N", help="seed of the rig's RNG")
    p.add_argument("--out", type=Path, metavar="DIR", help="folder for rig-metrics.json (default: none written)")
    p.add_argument(
        "--sched-fifo",
        type=int,
        default=0,
        metavar="PRIO",
        help="serve under SCHED_FIFO at this priority (1..99; needs root or CAP_SYS_NICE; 0 = off)",
    )
    p.add_argument("--cpu", type=int, action="append", metavar="N", help="run on these CPUs only (repeatable)")
    p.add_argument(
        "--hops", type=Path, metavar="FILE", help="mark when each tick's SYNC arrives and its frames leave; write here"
    )
    can_cli.add_bus_arguments(p)
    return p


def main(argv: list[str] | None = None, prog: str = "python -m canrig.rig_sim") -> int:
    """Parse *argv* and serve the rig; returns the exit status."""
    return run_from_namespace(build_parser(prog).parse_args(argv), prog)


def run_from_namespace(args: argparse.Namespace, prog: str) -> int:
    """Serve the rig described by parsed arguments *args* (see :func:`build_parser`)."""
    try:
        doc, source = read_toml(args.config) if args.config else ({}, None)
        run = doc.setdefault("run", {})
        for key, value in (("plant", args.plant), ("rate_hz", args.rate), ("seed", args.seed)):  # rate: power-on
            if value is not None:
                run[key] = value
        setup = rig_setup_from_doc(doc, file=args.config, source=source)
    except CanrigError as exc:  # a bad configuration or DBC: one line, nothing started
        return error(prog, exc)
    bus = open_bus(args, prog)
    if bus is None:
        return 2
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    if args.sched_fifo:
        refused = enter_sched_fifo(args.sched_fifo)
        if refused:
            print(f"{prog}: warning: {refused}; serving under normal scheduling", file=sys.stderr)
    refused = pin_cpus(getattr(args, "cpu", None))
    if refused:
        print(f"{prog}: warning: {refused}", file=sys.stderr)
    hop_file = getattr(args, "hops", None)
    hops = HopLog("rig", RIG_HOPS) if hop_file else None
    locked = None if args.rate is None else round(1e6 / args.rate)
    rig = RigOnBus(bus, setup, locked_period_us=locked)
    status = 0
    try:
        rig.start()
        quiet_gc()
        # a rig canrig starts for a lockstep run (its configuration says so) beats with the SYNC, so the
        # run's trace does not depend on the wall clock; any other beats on the wall clock from power-on
        rig.service.serve(stop, hops=hops, wall_clock=run.get("mode") != "lockstep")
    except BusLost as exc:
        print(f"{prog}: error: {exc}; drives faulted (zero torque)", file=sys.stderr)
        status = 1
    finally:
        with contextlib.suppress(Exception):  # a dead transport may fail to close; nothing left to do
            rig.bus.shutdown()
        if args.out is not None:
            args.out.mkdir(parents=True, exist_ok=True)
            metrics = rig.metrics()
            (args.out / "rig-metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
        if hops is not None and hop_file is not None:
            hops.write(hop_file)
    return status
