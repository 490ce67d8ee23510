"""``canrig identify``: the SEA link's vibration mode from an experiment or a recorded trace."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from canrig.firmware_py.apps import APPS
from canrig.tools.cli.common import Progress, UsageError, nonneg_int, positive_float, topology_overrides
from canrig.tools.run.config import BUSES, MODES, RIGS, Resolved, resolve

__all__ = ["add_subparser"]

DESCRIPTION = """\
Specific to paper A's SEA (the plant sea, whatever law it ran: a trace of any law's run will do).
Identify the SEA link's vibration mode (natural frequency and damping ratio with 95 % confidence
intervals, and the stiffness K and link inertia M where the data determines them), then write a
configuration with both planners retuned to it.

Two ways in:

  canrig identify --plant sea [bus flags as canrig run] [--config FILE] [--out DIR]
      runs the identification experiment (law `identify`: a slow move to the operating point, then
      bounded motor-position steps, each followed by a hold while the link rings) through the
      normal firmware, limiter, supervisor and watchdogs: on the virtual rig, a rig process, or a
      real drive (--rig none -i socketcan -c can0). The run folder goes to DIR/run/.

  canrig identify TRACE [--config FILE] [--out DIR]
      analyses a recorded trace: any canrig run (a rise-fir run's residual ring, say) or a trace
      of another logger (python -m can.logger .log/.asc/.blf/.csv/.trc, candump -l). The ENCODERS
      frames are decoded through the DBC; counts per turn and the rate come from --config, else
      the config.toml beside TRACE, else the defaults and the SYNC time stamps.

Writes DIR/identify.json (link_frequency_rad_s, damping_ratio: value and ci95, and more),
DIR/identified.toml (the configuration with [controller.fir] omega_c_rad_s and [controller.zvdd]
omega_rad_s retuned; `canrig run --config DIR/identified.toml` runs it) and DIR/identify.png.

Exit status: 0 identified, 1 the experiment faulted or the data cannot identify a mode, 2 bad
arguments, configuration or trace, 130 interrupted (what was recorded is kept).
"""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "identify",
        help="identify the SEA link's vibration mode and retune the planners to it",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("trace", nargs="?", type=Path, metavar="TRACE", help="a recorded trace to analyse (no experiment)")
    p.add_argument("--plant", choices=sorted(APPS), help="plant (identification is implemented for sea)")
    p.add_argument("--config", type=Path, metavar="FILE", help="configuration file (TOML), e.g. a run's config.toml")
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder (default runs/sea-identify-<UTC time>/)")
    g = p.add_argument_group("experiment (without TRACE)")
    g.add_argument("--mode", choices=MODES, help="lockstep (default) or realtime")
    g.add_argument("--rig", choices=RIGS, help="inproc, process or none (a real drive or a rig you started)")
    g.add_argument("--bus", choices=BUSES, help="virtual, remote or external")
    g.add_argument("-i", "--interface", metavar="INTERFACE", help="python-can interface of an external bus")
    g.add_argument("-c", "--channel", metavar="CHANNEL", help="python-can channel of an external bus")
    g.add_argument("-b", "--bitrate", type=int, metavar="BITRATE", help="bit rate for an external bus")
    g.add_argument("--seed", type=nonneg_int, metavar="N", help="seed of the rig's RNG (default 0)")
    g.add_argument("--fault", action="append", metavar="SPEC", dest="faults", help="inject a fault (as canrig run)")
    g.add_argument("--quiet", action="store_true", help="no progress display")
    a = p.add_argument_group("analysis")
    a.add_argument(
        "--rate", type=positive_float, metavar="HZ", help="control (SYNC) rate: of the experiment, or of the trace"
    )
    a.add_argument("--window", metavar="T0:T1", help="analyse only T0 <= t <= T1 s of the trace (either may be empty)")
    a.add_argument("--node", type=int, default=1, choices=(1, 2), help="drive node of the SEA (default 1)")
    a.add_argument(
        "--margin",
        type=positive_float,
        default=None,
        metavar="FRAC",
        help="relative band around the identified frequency the FIR-DF is designed for (default 0.1)",
    )
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    p.set_defaults(func=_main)


def _window(text: str | None) -> tuple[float | None, float | None]:
    if not text:
        return (None, None)
    lo, sep, hi = text.partition(":")
    try:
        if not sep:
            raise ValueError
        return (float(lo) if lo.strip() else None, float(hi) if hi.strip() else None)
    except ValueError:
        raise UsageError(f"--window {text!r}: expected T0:T1 in seconds, e.g. 1.6:5 or 2:") from None


def _planner_tables(config: Path | None, overrides: dict[str, Any]) -> tuple[Any, Any]:
    """The configured FIR-DF and ZVDD (what the retuning starts from)."""
    planner = {"reference": "", "planner": ""}  # the planners' tables, whatever law and reference the config runs
    fir = resolve(config, {**overrides, **planner, "law": "rise-fir"}).controller.tables["fir"]
    zvdd = resolve(config, {**overrides, **planner, "law": "rise-zvdd"}).controller.tables["zvdd"]
    return fir, zvdd


def _settings(resolved: Resolved, fir: Any, zvdd: Any, args: argparse.Namespace, **kw: Any) -> Any:
    from canrig.tools.identify.analyse import Settings
    from canrig.tools.identify.tuning import DEFAULT_MARGIN

    task = resolved.controller.task
    return Settings(
        node=args.node,
        motor_counts_per_rev=task.motor_counts_per_rev,
        link_counts_per_rev=task.link_counts_per_rev,
        margin=args.margin if args.margin is not None else DEFAULT_MARGIN,
        fir=fir,
        zvdd=zvdd,
        **kw,
    )


def _analyse(trace: Path, settings: Any, out: Path, base_doc: dict[str, Any]) -> int:
    from canrig.tools.identify.analyse import identify_trace
    from canrig.tools.identify.fit import FitError
    from canrig.tools.identify.output import summary_lines, write_outputs
    from canrig.tools.identify.series import SeriesError
    from canrig.tools.identify.window import WindowError
    from canrig.tools.trace.reader import TraceError

    try:
        ident = identify_trace(trace, settings)
    except (TraceError, SeriesError) as exc:
        raise UsageError(str(exc) if isinstance(exc, TraceError) else f"{trace}: {exc}") from None
    except (FitError, WindowError) as exc:
        print(f"canrig: cannot identify a mode: {exc}", file=sys.stderr)
        return 1
    paths = write_outputs(ident, out, base_doc)
    for line in summary_lines(ident):
        print(line)
    print(f"wrote {paths['json']}, {paths['toml']}, {paths['png']}")
    return 0


def _from_trace(args: argparse.Namespace) -> int:
    trace: Path = args.trace
    config = args.config
    if config is None and (trace.parent / "config.toml").is_file():
        config = trace.parent / "config.toml"
    resolved = resolve(config, {"plant": args.plant} if args.plant else None)
    if resolved.run.plant != "sea":
        raise UsageError(
            f"identification is implemented for the sea plant (the configuration says {resolved.run.plant})"
        )
    if args.rate is not None:
        rate: float | None = args.rate
        source = "--rate"
    elif config is not None:
        rate, source = resolved.run.rate_hz, f"configuration {config}"
    else:
        rate, source = None, ""
    fir, zvdd = _planner_tables(config, {})
    settings = _settings(resolved, fir, zvdd, args, rate_hz=rate, rate_source=source, window=_window(args.window))
    from canrig.tools.run.folder import default_run_dir

    out = args.out if args.out is not None else default_run_dir("sea", "identify")
    if config is None:
        print("no configuration: default counts per turn (motor 400000, link 65536)", file=sys.stderr)
    print(f"identifying from {trace}" + (f" with {config}" if config else ""))
    return _analyse(trace, settings, out, resolved.doc)


def _experiment(args: argparse.Namespace) -> int:
    from canrig.tools.run import session
    from canrig.tools.run.folder import default_run_dir

    if args.window:
        raise UsageError("--window applies to a TRACE; the experiment's window is its own plan")
    overrides: dict[str, Any] = {
        "plant": args.plant or "sea",
        **topology_overrides(args),
        "rate_hz": args.rate,
        "seed": args.seed,
        "faults": args.faults,
    }
    base = resolve(args.config, overrides)
    if base.run.plant != "sea":
        raise UsageError(f"identification is implemented for the sea plant, not {base.run.plant}")
    experiment = {**overrides, "law": "identify", "planner": "", "reference": ""}
    exc = resolve(args.config, experiment).controller.tables["excitation"]
    exp = resolve(args.config, {**experiment, "duration_s": exc.duration_s})
    fir, zvdd = _planner_tables(args.config, overrides)
    out = args.out if args.out is not None else default_run_dir("sea", "identify")
    run_dir = out / "run"
    print(
        f"identification experiment: {exc.steps} steps of {exc.step_rad:g} rad after a {exc.approach_s:g} s approach, "
        f"{exc.duration_s:g} s, {exp.run.mode} on {exp.run.bus} (rig {exp.run.rig}); run folder {run_dir}"
    )
    progress = Progress("sea/identify", enabled=False if args.quiet else None)
    try:
        outcome = session.run(exp, run_dir, progress=progress)
    finally:
        progress.close()
    code = outcome.exit_code
    if code == 1:
        print(
            "canrig: the identification run faulted: "
            + "; ".join(f"{f['reason']}: {f.get('detail', '')}" for f in outcome.metrics["faults"]),
            file=sys.stderr,
        )
        if exp.run.mode == "realtime" and outcome.metrics.get("deadline_misses"):
            print(
                f"canrig: the loop missed {outcome.metrics['deadline_misses']} deadlines: on a loaded machine run the "
                "experiment in lockstep (the default) or at a lower --rate",
                file=sys.stderr,
            )
        return 1
    if code == 2:
        print(f"canrig: error: refused to start: {outcome.result.refused}", file=sys.stderr)
        return 2
    task = exp.controller.task
    peak = max((j["peak_torque_nm"] for j in outcome.metrics["joints"]), default=0.0)
    print(f"experiment done: peak torque {peak:.2f} Nm (limit {task.torque_limit_nm:g} Nm)")
    settings = _settings(
        exp, fir, zvdd, args, rate_hz=exp.run.rate_hz, rate_source="the experiment", window=(exc.approach_s, None)
    )
    status = _analyse(run_dir / "trace.log", settings, out, base.doc)
    return 130 if code == 130 else status


def _main(args: argparse.Namespace) -> int:
    if args.trace is not None:
        experiment_flags = ("mode", "rig", "bus", "interface", "channel", "bitrate", "seed", "faults")
        given = [f for f in experiment_flags if getattr(args, f) is not None]
        if given:
            raise UsageError(f"--{given[0]} starts an experiment; it does not apply to a TRACE")
        return _from_trace(args)
    return _experiment(args)
