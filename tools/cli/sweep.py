"""``canrig sweep``: Monte Carlo robustness sweep over the plant's uncertainty."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from canrig.firmware_py.apps import APPS
from canrig.tools.cli.common import nonneg_int, positive_float

__all__ = ["add_subparser"]

DESCRIPTION = """\
Run --runs N rigs drawn from the plant's stated uncertainty, every --law on each (the same drawn
plant for every law), in lockstep, and summarise the distributions.

SEA draws: link inertia M ~ nominal x exp(N(0, 0.2)) (link frequency spread ~ +-10 %), stiffness
K ~ nominal x (1 + N(0, 0.1)) clipped to +-30 %, gear friction (viscous and Coulomb) ~ nominal x
U(0.5, 1.5), encoder noise ~ U(0, 2) counts. Arm: link 1 mass factor U(0.85, 1.15) on a and g1,
link 2 mass factor U(0.8, 1.2) on b, c and g2, viscous friction ~ nominal x U(0.5, 1.5) per joint.
Nominal values: the [rig.<plant>] table of --config (defaults without). The controller keeps its
nominal model: the sweep measures how it copes with the plant it gets.

Run i draws from numpy's generator seeded with SeedSequence(--seed, spawn_key=(i,)), so the same
run gives the same result on any worker; rerunning with the same seed reproduces runs.csv byte
for byte. Workers: a local process pool (--workers, default 2), or a Dask cluster: --cluster
local starts a distributed.LocalCluster of --workers processes on 127.0.0.1, --cluster
tcp://HOST:PORT uses a running scheduler (its workers need canrig installed). Dask is optional:
pip install 'canrig[sweep]'.

Writes DIR/runs.csv (one row per run: index, law, drawn parameters, results), DIR/sweep.json
(per law: p5/p50/p95 of residual vibration after 1.6 s, settling time and peak torque, how many
runs faulted or never settled) and DIR/sweep.png (the distributions). Ctrl-C stops it and writes
what finished (exit 130).
"""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="Monte Carlo robustness sweep of laws over the plant's uncertainty",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--plant", choices=sorted(APPS), default="sea", help="plant (default sea)")
    p.add_argument(
        "--law",
        action="append",
        dest="laws",
        metavar="LAW",
        help="a law to sweep, repeatable: a registered name (canrig.laws), FILE.py:CLASS or MODULE:CLASS "
        "(default: the plant's default law, rise-fir for sea); a plug-in law on a paper plant draws that "
        "plant's parameter distributions",
    )
    p.add_argument("--runs", type=nonneg_int, default=100, metavar="N", help="drawn plants (default 100)")
    p.add_argument("--seed", type=nonneg_int, default=0, metavar="S", help="seed of the sweep (default 0)")
    p.add_argument("--workers", type=nonneg_int, default=2, metavar="W", help="worker processes (default 2)")
    p.add_argument(
        "--cluster",
        metavar="ADDRESS",
        help="run on Dask: 'local' (a LocalCluster of --workers processes on 127.0.0.1) or tcp://HOST:PORT",
    )
    p.add_argument(
        "--cluster-timeout",
        type=positive_float,
        default=10.0,
        metavar="S",
        help="how long to keep trying to reach a tcp:// scheduler before exit 2 (default 10 s)",
    )
    p.add_argument(
        "--config", type=Path, metavar="FILE", help="configuration file: nominal plant, controller, duration"
    )
    p.add_argument(
        "--duration", type=positive_float, metavar="S", help="length of each run (default: --config's, else 5 s)"
    )
    p.add_argument("--out", type=Path, metavar="DIR", required=True, help="output folder")
    p.add_argument("--no-plot", action="store_true", help="skip sweep.png")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    p.set_defaults(func=_main)


class _Bar:
    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        self._last = -1.0

    def __call__(self, done: int, total: int, elapsed: float) -> None:
        if not self.enabled:
            return
        rate = done / elapsed if elapsed > 0 else 0.0
        eta = (total - done) / rate if rate > 0 else 0.0
        text = f"sweep [{'#' * int(30 * done / total):<30}] {done}/{total} plants, {rate:.2f}/s, ETA {eta:5.0f} s"
        if self.tty:
            sys.stderr.write("\r" + text)
        elif elapsed - self._last >= 5.0 or done == total:
            sys.stderr.write(text + "\n")
            self._last = elapsed
        else:
            return
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            sys.stderr.write("\n")


def _main(args: argparse.Namespace) -> int:
    from canrig.firmware_py.apps import default_law
    from canrig.tools.sweep import run_sweep
    from canrig.tools.sweep.report import summary_table

    laws = tuple(args.laws or (default_law(args.plant),))
    if args.workers < 1:
        from canrig.tools.cli.common import UsageError

        raise UsageError("--workers must be >= 1")
    bar = _Bar(not args.quiet)
    try:
        outcome = run_sweep(
            args.out,
            plant=args.plant,
            laws=laws,
            runs=args.runs,
            seed=args.seed,
            workers=args.workers,
            cluster=args.cluster,
            cluster_timeout_s=args.cluster_timeout,
            config=args.config,
            duration_s=args.duration,
            progress=bar,
            note=None if args.quiet else (lambda s: print(f"sweep: {s}", file=sys.stderr)),
            plot=not args.no_plot,
        )
    finally:
        bar.close()
    print(summary_table(outcome.summary))
    print(f"sweep: {outcome.out_dir} (runs.csv, sweep.json{'' if args.no_plot else ', sweep.png'})")
    if outcome.interrupted:
        print(
            f"canrig: interrupted after {outcome.summary['runs_done']} of {args.runs} plants; outputs written",
            file=sys.stderr,
        )
    return outcome.exit_code
