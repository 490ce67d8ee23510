"""``canrig run``: one experiment, written to a run folder."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from canrig.firmware_py.apps import APPS
from canrig.firmware_py.apps.sea import PLANNERS
from canrig.tools.bus.server import RELAYS
from canrig.tools.cli.common import (
    Progress,
    UsageError,
    format_metrics,
    nonneg_int,
    positive_float,
    topology_overrides,
)
from canrig.tools.run.config import BUSES, MODES, RIGS, resolve
from canrig.tools.trace.recorder import TRACE_WRITERS, trace_format

__all__ = ["add_process_arguments", "add_subparser", "compute_warning", "cpu_spec", "run_and_report"]

DESCRIPTION = """\
Run one experiment: the controller (firmware_py) against the rig (rig_sim), every frame between
them a real CAN frame through python-can. Writes metrics.json, trace.log (candump format; --trace
FILE picks another path and, by its suffix, another format), config.toml (the complete effective
configuration), samples.csv and plot.png (not with --no-plot) into the run folder. `canrig replay DIR/trace.log`
checks later whether the controller still sends exactly the same frames.

Flags override the values of --config, so `canrig run --config runs/X/config.toml` repeats run X
exactly and `canrig run --config runs/X/config.toml --duration 1` shortens it.

Before the drives are enabled the controller runs its pre-flight checks: for the two-link arm's
saturated laws (atan, tanh) the a-priori torque bound of paper B's eq. 4 must stay within each
drive's limit, or the run is refused (exit 2, naming joint, bound and limit); --force runs it
anyway.

--law takes any law of the registry: a registered name (canrig.laws, the papers' laws included),
FILE.py:CLASS or MODULE:CLASS (docs/running.md, "Your own law"). Around every law the limiter
clamps the demand, the plausibility checks and watchdogs apply; an exception, a NaN or an
infinity from the law is a safe stop (exit 1) naming the law, the tick and the exception. A
real-time run warns when the application's p99 compute time exceeds a quarter of the period.

Exit status: 0 success, 1 the run faulted, 2 bad arguments or configuration, or refused by a
pre-flight check, 130 interrupted (the run folder is still written).
"""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "run", help="run one experiment", description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument(
        "--plant", metavar="PLANT", help=f"plant the rig simulates: {', '.join(sorted(APPS))} (default: sea)"
    )
    p.add_argument(
        "--law",
        metavar="LAW",
        help="control law: a registered name (canrig.laws: rise-fir, rise-zvdd, rise, sgc, ogc, esc, identify for "
        "sea; atan, tanh, linear for arm2; and any installed package's), FILE.py:CLASS or MODULE:CLASS "
        "(default: the plant's, rise-fir for sea, atan for arm2)",
    )
    p.add_argument(
        "--planner",
        choices=tuple(PLANNERS),
        help="SEA: where the law's motor reference comes from: fir (paper A's FIR-DF-shaped base trajectory), "
        "zvdd, step (the bare base trajectory), none (the set point), excitation (canrig identify's); "
        "default: the law's own, else fir",
    )
    p.add_argument(
        "--reference",
        metavar="SPEC",
        help="a reference plug-in, FILE.py:CLASS, MODULE:CLASS or a name in canrig.references: the arm's "
        "joint references (default paper-b), or the SEA link's reference instead of a planner",
    )
    p.add_argument(
        "--mode",
        choices=MODES,
        help="lockstep (default): SYNC k+1 as soon as command k is out; realtime: SYNC k at "
        "t0 + k/rate on the monotonic clock",
    )
    p.add_argument(
        "--rig",
        choices=RIGS,
        help="inproc: the rig in this process (default for lockstep); process: the rig as a child "
        "process (default for realtime); none: something else answers on the bus",
    )
    p.add_argument(
        "--bus",
        choices=BUSES,
        help="direct: canrig's lean in-process bus, python-can interface canrig_direct (default with "
        "an inproc rig); virtual: python-can's in-process bus (same trace, slower); remote: a "
        "python-can-remote server on 127.0.0.1 started for the run (default with a rig "
        "process); external: the bus given by --interface/--channel",
    )
    p.add_argument(
        "-i",
        "--interface",
        metavar="INTERFACE",
        help="python-can interface of an external bus, e.g. socketcan, or remote to join a running "
        "server (implies --bus external)",
    )
    p.add_argument(
        "-c",
        "--channel",
        metavar="CHANNEL",
        help="python-can channel of an external bus, e.g. vcan0, can0, ws://127.0.0.1:54701/",
    )
    p.add_argument("-b", "--bitrate", type=int, metavar="BITRATE", help="bit rate for an external bus")
    p.add_argument("--duration", type=positive_float, metavar="S", help="experiment length in seconds (default 5)")
    p.add_argument("--rate", type=positive_float, metavar="HZ", help="control and SYNC rate (default 1000)")
    p.add_argument("--seed", type=nonneg_int, metavar="N", help="seed of the rig's RNG (default 0)")
    p.add_argument(
        "--profile",
        choices=("canrig", "cia402"),
        help="bus profile: canrig (canrig's frames with SYNC counter and CRC-8) or cia402 (what a stock "
        "CiA 402 drive speaks: torques in per mille of the rated torque, no counter, no CRC); default canrig",
    )
    p.add_argument(
        "--fault",
        action="append",
        metavar="SPEC",
        dest="faults",
        help="inject a fault, repeatable: [SIDE:]KIND=ARGS[@MESSAGE] with SIDE rig (default: frames "
        "the rig sends) or ctrl (frames the controller sends) and KIND one of drop=P, burst=P:L, "
        "delay=P:N, duplicate=P, reorder=P, corrupt=P, stuck=T0:DUR, spike=T:COUNTS (encoder "
        "faults, rig side); e.g. --fault drop=0.01 --fault ctrl:corrupt=0.001. Seeded by --seed",
    )
    p.add_argument("--config", type=Path, metavar="FILE", help="configuration file (TOML), e.g. a run's config.toml")
    p.add_argument("--out", type=Path, metavar="DIR", help="run folder (default runs/<plant>-<law>-<UTC time>/)")
    p.add_argument(
        "--trace",
        type=Path,
        metavar="FILE",
        help="trace file; its suffix picks the format: .log (candump), .asc, .blf, .csv, "
        "or .log.gz/.asc.gz/.csv.gz (default DIR/trace.log)",
    )
    p.add_argument(
        "--trace-writer",
        choices=TRACE_WRITERS,
        default="run",
        help="who writes a lockstep trace: run (the run itself, default) or process (a writer process "
        "beside it; the same bytes, measured slower on 2 CPUs: docs/performance.md)",
    )
    p.add_argument(
        "--no-plot",
        action="store_true",
        help="write no plot.png (saves matplotlib's ~0.2 s of CPU a run: for scripts that read only "
        "metrics.json, samples.csv or the trace)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        default=None,
        help="start even if a pre-flight check (the a-priori torque bound) refuses",
    )
    p.add_argument(
        "--monitor",
        action="store_true",
        help="watch the run live with canrig monitor on its own bus (a child process on a remote or external "
        "bus, a thread on the virtual bus); replaces the progress display",
    )
    add_process_arguments(p)
    p.add_argument("--quiet", action="store_true", help="print only the run folder")
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    p.set_defaults(func=_main)


def add_process_arguments(p: argparse.ArgumentParser) -> None:
    """``--relay`` and ``--cpus``: how the processes of a run are carried out (no effect on the trace)."""
    p.add_argument(
        "--relay",
        choices=RELAYS,
        default="hub",
        help="bus server of --bus remote: hub (canrig's one-thread relay, default) or can-remote "
        "(python-can-remote's RemoteServer); both speak python-can-remote's protocol",
    )
    p.add_argument(
        "--cpus",
        type=cpu_spec,
        default={},
        metavar="SPEC",
        help="CPU affinity per process, e.g. controller=1,rig=0,server=0 (a process may list several "
        "CPUs: rig=0+1); default: the kernel decides",
    )


def cpu_spec(text: str) -> dict[str, tuple[int, ...]]:
    """``controller=1,rig=0,server=0`` -> ``{"controller": (1,), ...}``."""
    out: dict[str, tuple[int, ...]] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        name, _, cpus = part.partition("=")
        if name not in ("controller", "rig", "server") or not cpus:
            raise argparse.ArgumentTypeError(f"{part!r}: expected controller=N, rig=N or server=N")
        try:
            out[name] = tuple(int(c) for c in cpus.split("+"))
        except ValueError:
            raise argparse.ArgumentTypeError(f"{part!r}: CPUs are integers, e.g. rig=0+1") from None
    return out


def run_and_report(
    overrides: dict,
    config: Path | None,
    out: Path | None,
    quiet: bool,
    trace: Path | None = None,
    options: Any = None,
    monitor: bool = False,
) -> int:
    """Resolve, run, print the table; return the exit status."""
    from canrig.tools.run import session  # imported late (numpy, the controller): keeps `canrig --help` fast
    from canrig.tools.run.folder import default_run_dir

    if trace is not None:
        try:
            trace_format(trace)
        except ValueError as exc:
            raise UsageError(f"--trace: {exc}") from None
    resolved = resolve(config, overrides)
    out_dir = out if out is not None else default_run_dir(resolved.run.plant, resolved.run.law)
    progress = Progress(f"{resolved.run.plant}/{resolved.run.law}", enabled=False if quiet or monitor else None)
    attach = None
    if monitor:
        from canrig.tools.monitor.attach import monitor_attacher

        # lockstep SYNCs keep no period: the monitor then reads the pace from the first SYNCs
        attach = monitor_attacher(rate_hz=resolved.run.rate_hz if resolved.run.mode == "realtime" else None)
    try:
        outcome = session.run(resolved, out_dir, progress=progress, trace_path=trace, options=options, monitor=attach)
    finally:
        progress.close()
    if not quiet and outcome.result.refused is None:
        print(format_metrics(outcome.metrics))
        compute = (outcome.metrics.get("law_compute") or {}).get("compute_us") or {}
        if compute.get("p50") is not None:
            print(
                f"compute per tick (the application, the law included): p50 {compute['p50']:.1f} us, "
                f"p99 {compute['p99']:.1f} us, max {compute['max']:.1f} us"
            )
    print(f"run folder: {outcome.out_dir}")
    warning = compute_warning(outcome.metrics, resolved.run.mode, resolved.run.period_s)
    if warning:
        print(f"canrig: warning: {warning}", file=sys.stderr)
    stalled = host_stall_line(outcome.metrics.get("loop"))
    if stalled:
        print(stalled, file=sys.stderr)
    if outcome.result.refused is not None:
        print(f"canrig: error: refused to start: {outcome.result.refused}", file=sys.stderr)
    elif outcome.result.faulted:
        print(
            "canrig: the run faulted: "
            + "; ".join(f"{f['reason']}: {f.get('detail', '')}" for f in outcome.metrics["faults"]),
            file=sys.stderr,
        )
    elif outcome.result.interrupted:
        print(f"canrig: interrupted after {outcome.result.ticks} ticks; run folder written", file=sys.stderr)
    return outcome.exit_code


def compute_warning(metrics: dict[str, Any], mode: str, period_s: float) -> str | None:
    """A real-time run whose application p99 compute time exceeds a quarter of the period: the
    sentence saying so (``None`` otherwise, and always in lockstep, where time does not count)."""
    compute = (metrics.get("law_compute") or {}).get("compute_us") or {}
    p99 = compute.get("p99")
    if mode != "realtime" or p99 is None or p99 <= period_s * 1e6 / 4:
        return None
    return (
        f"law {metrics.get('law')}: p99 compute time {p99:.1f} us per tick exceeds a quarter of the "
        f"{period_s * 1e6:g} us period; the loop may miss deadlines (metrics.json law_compute)"
    )


def host_stall_line(loop: dict[str, Any] | None) -> str | None:
    """One line when the host stalled the controller longer than its watchdog allows (``loop`` of
    ``metrics.json``: ``largest_sync_gap_us`` over ``sync_gap_allowance_us``), else ``None``."""
    if not loop or not loop.get("sync_gaps_over_allowance"):
        return None
    n = loop["sync_gaps_over_allowance"]
    host = loop.get("host") or {}
    known = [
        f"{name} {host[key]:g} ms"
        for key, name in (("steal_ms", "steal"), ("runqueue_wait_ms", "run-queue wait"))
        if host.get(key) is not None
    ]
    return (
        f"canrig: the host stalled the controller: SYNCs {1e-3 * loop['largest_sync_gap_us']:.1f} ms apart at tick "
        f"{loop.get('largest_sync_gap_tick')} ({n} gap{'' if n == 1 else 's'} over the "
        f"{1e-3 * loop['sync_gap_allowance_us']:.1f} ms the watchdog allows)"
        + (f"; during the run: {', '.join(known)}" if known else "")
        + ": blame the machine, not the drive"
    )


def _main(args: argparse.Namespace) -> int:
    overrides = {
        "plant": args.plant,
        "law": args.law,
        "planner": args.planner,
        "reference": args.reference,
        **topology_overrides(args),
        "duration_s": args.duration,
        "rate_hz": args.rate,
        "seed": args.seed,
        "profile": args.profile,
        "faults": args.faults,
        "force": args.force,
    }
    from canrig.tools.run.session import RunOptions

    return run_and_report(
        overrides,
        args.config,
        args.out,
        args.quiet,
        args.trace,
        RunOptions(relay=args.relay, cpus=args.cpus, trace_writer=args.trace_writer, plot=not args.no_plot),
        monitor=args.monitor,
    )
