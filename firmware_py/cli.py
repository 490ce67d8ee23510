"""``python -m canrig.firmware_py``: the controller alone on any python-can bus (hardware in the loop).

Whatever answers on the bus (the rig process, a real drive) gets SYNC, the enable sequence and
torque commands, exactly as in ``canrig run``. Exit 0 on success, 1 when the run faulted, 2 on
bad arguments or configuration or when a pre-flight check refused to start (``--force`` overrides).
``--out DIR`` writes ``samples.csv`` and ``controller.json``.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import sys
from pathlib import Path
from typing import Any

from can import cli as can_cli

from canrig.firmware_py.apps import APPS
from canrig.firmware_py.config import build_app, controller_setup_from_doc
from canrig.firmware_py.loop import LockstepLoop
from canrig.firmware_py.realtime import RealtimeLoop
from canrig.runtime.configfile import ConfigError, read_toml
from canrig.runtime.errors import CanrigError
from canrig.runtime.nodecli import error, open_bus

__all__ = ["build_parser", "main"]


def build_parser(prog: str = "python -m canrig.firmware_py") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0].split(": ", 1)[1])
    p.add_argument("--config", type=Path, metavar="FILE", help="configuration file ([run] and [controller*])")
    p.add_argument("--plant", choices=sorted(APPS), help="plant (default: run.plant, else sea)")
    p.add_argument("--law", help="control law (default: run.law, else the plant's first)")
    p.add_argument("--rate", type=float, metavar="HZ", help="control and SYNC rate (default 1000)")
    p.add_argument("--duration", type=float, metavar="S", help="experiment length (default 5)")
    p.add_argument("--mode", choices=("lockstep", "realtime"), help="lockstep (default) or realtime")
    p.add_argument("--profile", choices=("canrig", "cia402"), help="bus profile (default: run.profile, else canrig)")
    p.add_argument(
        "--force",
        action="store_true",
        default=None,
        help="start even if a pre-flight check (the a-priori torque bound) refuses",
    )
    p.add_argument("--out", type=Path, metavar="DIR", help="write samples.csv and controller.json here")
    can_cli.add_bus_arguments(p)
    return p


def main(argv: list[str] | None = None, prog: str = "python -m canrig.firmware_py") -> int:
    args = build_parser(prog).parse_args(argv)
    try:
        doc, source = read_toml(args.config) if args.config else ({}, None)
        run = doc.setdefault("run", {})
        for key, value in (
            ("plant", args.plant),
            ("law", args.law),
            ("rate_hz", args.rate),
            ("duration_s", args.duration),
            ("mode", args.mode),
            ("force", args.force),
            ("profile", args.profile),
        ):
            if value is not None:
                run[key] = value
        setup = controller_setup_from_doc(doc, file=args.config, source=source)
        duration = float(run.get("duration_s", 5.0))
        if not duration > 0:
            raise ConfigError(f"run.duration_s = {duration}: must be > 0", file=args.config, key="run.duration_s")
    except CanrigError as exc:  # a bad configuration or DBC: one line, nothing started
        return error(prog, exc)
    bus = open_bus(args, prog)
    if bus is None:
        return 2
    app = build_app(setup)
    common: dict[str, Any] = dict(
        rate_hz=setup.rate_hz,
        ticks=max(1, round(duration * setup.rate_hz)),
        params=setup.controller,
        boot="reset",
        bringup=setup.bringup,
    )
    try:
        if run.get("mode") == "realtime":
            result = RealtimeLoop(bus, app, realtime=setup.realtime, **common).run()
        else:
            result = LockstepLoop(bus, app, **common).run()
    finally:
        with contextlib.suppress(Exception):  # a dead transport may fail to close
            bus.shutdown()
    if result.refused is not None:
        print(f"{prog}: error: refused to start: {result.refused}", file=sys.stderr)
    summary = {
        "ticks": result.ticks,
        "faults": [f.to_json() for f in result.faults],
        "interrupted": result.interrupted,
        "deadline_misses": result.deadline_misses,
        "missing_feedback": result.missing_feedback,
        "held_ticks": result.held_ticks,
        "loop": result.loop,
        "refused": result.refused,
        "controller": app.diagnostics(),
        "frames": {
            "sent": dict(result.frames_sent),
            "received": dict(result.frames_received),
            "rejected": dict(result.frames_rejected),
        },
    }
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        with open(args.out / "samples.csv", "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(result.columns)
            w.writerows([f"{v:.10g}" for v in row] for row in result.rows)
        (args.out / "controller.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    print(f"ticks {result.ticks}, faults {len(result.faults)}")
    for f in result.faults:
        print(f"fault: {f.reason} at tick {f.tick}: {f.detail}", file=sys.stderr)
    if result.refused is not None:
        print(f"{prog}: error: refused to start: {result.refused}", file=sys.stderr)
        return 2
    return 130 if result.interrupted else (1 if result.faulted else 0)
