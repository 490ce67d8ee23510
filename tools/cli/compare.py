"""``canrig compare``: several laws on the same rig, side by side."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from canrig.tools.cli.common import Progress, nonneg_int, positive_float

__all__ = ["add_subparser"]

DESCRIPTION = """\
Run every --law once on the same rig (the same configuration, plant, seed and duration; only the
law differs), in lockstep, each through canrig run's own session into a run folder of its own
(DIR/runs/1-LAW, 2-LAW, ...), and write:

  DIR/compare.md    the metrics side by side, one column per law: settling time, overshoot,
                    residual vibration, steady-state, RMS and late errors, peak demand and
                    torque, ticks beyond the torque limit, compute time per tick (when the run
                    reports it), trace digest; with --runs the Monte Carlo p5/p50/p95
  DIR/compare.json  the same numbers (and each run's metrics per joint, its faults)
  DIR/compare.png   every law's position, error and commanded torque, overlaid

A law is any spec canrig run --law takes. With --runs N the same laws also sweep N plants drawn
from the plant's uncertainty (canrig sweep, --seed S, into DIR/sweep/), and the distributions go
beside the nominal runs. compare.json and compare.md are rewritten after every finished run, so
Ctrl-C keeps what finished (exit 130).

  canrig compare --plant sea --law rise-fir --law rise-zvdd --law sgc --out runs/cmp
  canrig compare --plant sea --law rise-fir --law ./my_pd.py:PD --runs 50 --out runs/cmp

Exit status: 0 every run completed, 1 a run faulted or was refused (a law's run, or a drawn
plant of --runs), 2 bad arguments or configuration (checked for every law before anything runs),
130 interrupted.
"""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "compare",
        help="run several laws on the same rig and compare their metrics",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--plant", metavar="PLANT", help="plant (default: --config's, else sea)")
    p.add_argument(
        "--law",
        action="append",
        dest="laws",
        metavar="LAW",
        required=True,
        help="a law to compare, repeatable, in the order of the table: a registered name (rise-fir, ...), "
        "FILE.py:CLASS or MODULE:CLASS",
    )
    p.add_argument("--config", type=Path, metavar="FILE", help="configuration file (TOML) every run starts from")
    p.add_argument(
        "--duration", type=positive_float, metavar="S", help="length of every run (default: --config's, else 5 s)"
    )
    p.add_argument(
        "--runs",
        type=nonneg_int,
        default=0,
        metavar="N",
        help="also sweep N drawn plants (canrig sweep) and show the distributions (default 0: none)",
    )
    p.add_argument("--seed", type=nonneg_int, default=0, metavar="S", help="seed of the Monte Carlo sweep (default 0)")
    p.add_argument(
        "--workers", type=nonneg_int, default=2, metavar="W", help="worker processes of the sweep (default 2)"
    )
    p.add_argument("--out", type=Path, metavar="DIR", required=True, help="output folder")
    p.add_argument("--no-plot", action="store_true", help="skip compare.png and the runs' plot.png")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from canrig.tools.cli.common import UsageError
    from canrig.tools.cli.sweep import _Bar
    from canrig.tools.compare import run_compare
    from canrig.tools.compare.table import table_rows

    if args.workers < 1:
        raise UsageError("--workers must be >= 1")
    bar = _Bar(not args.quiet)
    try:
        outcome = run_compare(
            args.out,
            plant=args.plant,
            laws=tuple(args.laws),
            config=args.config,
            duration_s=args.duration,
            runs=args.runs,
            sweep_seed=args.seed,
            workers=args.workers,
            note=None if args.quiet else (lambda s: print(f"compare: {s}", file=sys.stderr, flush=True)),
            progress=None if args.quiet else Progress,
            sweep_progress=bar,
            plot=not args.no_plot,
        )
    finally:
        bar.close()
    rows = table_rows(outcome.doc, code="")
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    for row in rows:
        print("  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(row, widths))).rstrip())
    print(f"compare: {outcome.out_dir} (compare.md, compare.json{'' if args.no_plot else ', compare.png'}, runs/)")
    for r in outcome.runs:
        if r.exit_code != 0:
            print(f"canrig: {r.law}: {r.status}", file=sys.stderr)
    if outcome.sweep:
        for law, e in outcome.sweep["per_law"].items():
            if e["faulted"]:
                print(f"canrig: {law} faulted on {e['faulted']} of {e['runs']} drawn plants", file=sys.stderr)
    if outcome.interrupted:
        print(
            f"canrig: interrupted after {len(outcome.runs)} of {len(args.laws)} laws; outputs written", file=sys.stderr
        )
    return outcome.exit_code
