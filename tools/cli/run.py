"""``canrig run``: one experiment, written to a run folder."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from firmware_py.apps import APPS, laws_for
from tools.cli.common import Progress, format_metrics, nonneg_int, positive_float
from tools.runconfig import BUSES, MODES, resolve
from tools.rundir import default_run_dir

__all__ = ["add_subparser", "run_and_report"]

DESCRIPTION = """\
Run one experiment: the controller (firmware_py) against the rig (rig_sim), every frame between
them a real CAN frame through python-can. Writes metrics.json, trace.log (candump format),
config.toml (the complete effective configuration), samples.csv and plot.png into the run folder.

Flags override the values of --config, so `canrig run --config runs/X/config.toml` repeats run X
exactly and `canrig run --config runs/X/config.toml --duration 1` shortens it.

Before the drives are enabled the controller runs its pre-flight checks: for the two-link arm's
saturated laws (atan, tanh) the a-priori torque bound of paper B's eq. 4 must stay within each
drive's limit, or the run is refused (exit 2, naming joint, bound and limit); --force runs it
anyway.

Exit status: 0 success, 1 the run faulted, 2 bad arguments or configuration, or refused by a
pre-flight check, 130 interrupted (the run folder is still written).
"""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    all_laws = sorted({law for plant in APPS for law in laws_for(plant)})
    p = subparsers.add_parser("run", help="run one experiment", description=DESCRIPTION,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--plant", choices=sorted(APPS), help="plant the rig simulates (default: sea)")
    p.add_argument("--law", choices=all_laws, help="control law (default: the plant's first, rise-fir for sea)")
    p.add_argument("--mode", choices=MODES, help="lockstep: SYNC k+1 as soon as command k is out (default)")
    p.add_argument("--bus", choices=BUSES, help="virtual: python-can's in-process virtual bus (default)")
    p.add_argument("--duration", type=positive_float, metavar="S", help="experiment length in seconds (default 5)")
    p.add_argument("--rate", type=positive_float, metavar="HZ", help="control and SYNC rate (default 1000)")
    p.add_argument("--seed", type=nonneg_int, metavar="N", help="seed of the rig's RNG (default 0)")
    p.add_argument("--config", type=Path, metavar="FILE", help="configuration file (TOML), e.g. a run's config.toml")
    p.add_argument("--out", type=Path, metavar="DIR", help="run folder (default runs/<plant>-<law>-<UTC time>/)")
    p.add_argument("--force", action="store_true", default=None,
                   help="start even if a pre-flight check (the a-priori torque bound) refuses")
    p.add_argument("--quiet", action="store_true", help="print only the run folder")
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    p.set_defaults(func=_main)


def run_and_report(overrides: dict, config: Path | None, out: Path | None, quiet: bool) -> int:
    """Resolve, run, print the table; return the exit status."""
    from tools import session  # imported late: keeps `canrig --help` fast

    resolved = resolve(config, overrides)
    out_dir = out if out is not None else default_run_dir(resolved.run.plant, resolved.run.law)
    progress = Progress(f"{resolved.run.plant}/{resolved.run.law}", enabled=None if not quiet else False)
    try:
        outcome = session.run(resolved, out_dir, progress=progress)
    finally:
        progress.close()
    if not quiet and outcome.result.refused is None:
        print(format_metrics(outcome.metrics))
    print(f"run folder: {outcome.out_dir}")
    if outcome.result.refused is not None:
        print(f"canrig: error: refused to start: {outcome.result.refused}", file=sys.stderr)
    elif outcome.result.faulted:
        print("canrig: the run faulted: " + "; ".join(
            f"{f['reason']}: {f.get('detail', '')}" for f in outcome.metrics["faults"]), file=sys.stderr)
    elif outcome.result.interrupted:
        print(f"canrig: interrupted after {outcome.result.ticks} ticks; run folder written", file=sys.stderr)
    return outcome.exit_code


def _main(args: argparse.Namespace) -> int:
    overrides = {"plant": args.plant, "law": args.law, "mode": args.mode, "bus": args.bus,
                 "duration_s": args.duration, "rate_hz": args.rate, "seed": args.seed,
                 "force": args.force}
    return run_and_report(overrides, args.config, args.out, args.quiet)
