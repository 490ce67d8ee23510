"""``canrig bench``: how fast the codec is, and how loaded the bus is."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from canrig.tools.cli.common import UsageError

__all__ = ["add_subparser"]

DESCRIPTION = """\
Measure, side by side in one run:
  (d) encode and decode of every DBC message with cantools and with canrig's compiled codec
      (us per frame, best of N perf_counter_ns loops, measured round-robin; ratio = cantools/canrig);
  (a) the raw python-can virtual bus cost of exactly one tick's frames, per plant (and the same
      over canrig's direct bus);
  (b) the full lockstep closed loop (sea/rise-fir, arm2/atan) in ticks/s on the direct bus (the
      default), without the trace recorder, and on python-can's virtual bus, with its ratio to (a)
      on wall time and on thread CPU time (targets: sea <= 2, arm2 <= 2.5), the recorder's cost
      per tick, and the digest check (both buses must give the same trace_digest; exit 1 if
      not); broken down into bus, codec, firmware step, physics and the rest; (b') the same with
      each optimisation undone;
  (c) the firmware step (estimate -> plan -> law -> limit) of every law, us per tick;
  (e) the worst-case bus load (bit stuffing included) of each plant's frame schedule at 1 kHz on
      1 Mbit/s, computed from the DBC.
--sweep measures instead canrig sweep's runs per second with 1 and 2 local workers and with a
2-worker Dask LocalCluster, side by side (the same drawn plants; their rows must be identical).
--recorder measures instead what the trace recorder costs a lockstep tick, in paired rounds (no
trace, the recorder in-process, the recorder with its writer process, one right after the other
in a rotating order; --rounds N per plant, default 12, 10 000 ticks each; about 2 minutes): the
medians and quartiles of its share of the tick, its own code's share, the writer's tick against
the in-process one, and the digest check.
Prints tables; --json FILE writes the numbers (lockstep_ticks_per_s, raw_bus_ticks_per_s,
firmware_step_us, codec_speedup, bus_load_pct, ...). Nothing is asserted: the numbers move with
the load on the machine. --quick takes about 15 s, the full bench about a minute.
"""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "bench",
        help="benchmark codec, bus, closed loop and firmware step; budget the bus load",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--json", type=Path, metavar="FILE", help="also write the results as JSON to FILE")
    p.add_argument("--quick", action="store_true", help="fewer and shorter repeats (noisier)")
    p.add_argument(
        "--sweep",
        action="store_true",
        help="instead: canrig sweep's throughput with 1 and 2 local workers and a 2-worker Dask LocalCluster",
    )
    p.add_argument(
        "--recorder",
        action="store_true",
        help="instead: the trace recorder's cost per lockstep tick, in paired rounds (in-process and writer process)",
    )
    p.add_argument("--rounds", type=int, metavar="N", help="with --recorder: paired rounds per plant (default 12)")
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from canrig.tools.bench import run_bench  # imported late: keeps `canrig --help` fast

    if args.json is not None and not args.json.parent.is_dir():
        raise UsageError(f"--json {args.json}: directory {args.json.parent} does not exist")
    if args.recorder and args.sweep:
        raise UsageError("--recorder and --sweep: pick one")
    if args.rounds is not None and (not args.recorder or args.rounds < 1):
        raise UsageError(f"--rounds {args.rounds}: needs --recorder and a count of at least 1")
    verbose = sys.stderr.isatty()

    def note(label: str) -> None:
        if verbose:
            print(f"bench: {label} ...", file=sys.stderr, flush=True)

    result = run_bench(quick=args.quick, note=note, sweep=args.sweep, recorder=args.recorder, rounds=args.rounds)
    print(result.text())
    print(f"\nbench {'--quick ' if args.quick else ''}took {result.data['bench']['elapsed_s']:.1f} s")
    if args.json is not None:
        try:
            args.json.write_text(json.dumps(result.data, indent=2) + "\n")
        except OSError as exc:
            raise UsageError(f"--json {args.json}: cannot write: {exc.strerror}") from None
        print(f"json: {args.json}")
    if not result.data["bench"]["digest_ok"]:
        print("canrig: error: contenders that must agree did not (trace digests or sweep rows)", file=sys.stderr)
        return 1
    return 0
