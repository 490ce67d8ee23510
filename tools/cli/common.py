"""Helpers shared by the subcommands: argument types, progress display, the metrics table."""

from __future__ import annotations

import argparse
import importlib
import math
import sys
import time
from typing import Any

from canrig.runtime.errors import CanrigError

__all__ = [
    "Progress",
    "UsageError",
    "add_tool_subparser",
    "format_metrics",
    "nonneg_int",
    "positive_float",
    "topology_overrides",
]


class UsageError(CanrigError, ValueError):
    """A bad command-line value (exit 2)."""

    exit_code = 2


def add_tool_subparser(
    subparsers: argparse._SubParsersAction, name: str, module: str, *, help: str, description: str
) -> None:
    """Register subcommand *name* for the tool *module* (dotted name), which defines
    ``add_arguments(parser)`` (its flags) and ``run(args) -> int`` (its exit status); ``--debug``
    is added, *description* shown as written. The module's ``python -m`` entry point parses the
    same flags."""
    p = subparsers.add_parser(
        name, help=help, description=description, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    importlib.import_module(module).add_arguments(p)
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    p.set_defaults(func=lambda args: int(importlib.import_module(module).run(args)))


def topology_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The ``[run]`` keys of the run/rig/bus flags (``add_process_arguments`` of ``canrig run``):
    mode, rig, bus (``external`` when only an interface or a channel is given), interface, channel,
    bitrate."""
    bus = args.bus
    if bus is None and (args.interface or args.channel):
        bus = "external"
    return {
        "mode": args.mode,
        "rig": args.rig,
        "bus": bus,
        "interface": args.interface,
        "channel": args.channel,
        "bitrate": args.bitrate,
    }


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: must be a number > 0")
    return v


def nonneg_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: must be >= 0")
    return v


class Progress:
    """Progress on stderr: a live bar on a terminal, else a line every *every_s* seconds.

    :param enabled: ``False`` silences it; ``None`` (default) shows it.
    """

    def __init__(self, label: str, enabled: bool | None = None, every_s: float = 2.0) -> None:
        self.label = label
        self.enabled = True if enabled is None else enabled
        self.tty = sys.stderr.isatty()
        self.every_s = every_s
        self._t0 = time.monotonic()
        self._last = self._t0
        self._shown = False

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        frac = done / total if total else 1.0
        if self.tty:
            bar = "#" * int(30 * frac)
            sys.stderr.write(f"\r{self.label} [{bar:<30}] {done}/{total} ticks {now - self._t0:5.1f} s")
            self._shown = True
        elif now - self._last >= self.every_s:
            sys.stderr.write(f"{self.label}: {done}/{total} ticks ({100 * frac:.0f} %), {now - self._t0:.1f} s\n")
            self._last = now
        else:
            return
        sys.stderr.flush()

    def close(self) -> None:
        if self._shown:
            sys.stderr.write("\n")
            sys.stderr.flush()
            self._shown = False


def _deg(x: float | None) -> str:
    return "-" if x is None else f"{math.degrees(x):.3f}"


def _num(x: float | None, fmt: str = ".3f") -> str:
    return "-" if x is None else format(x, fmt)


def format_metrics(m: dict[str, Any]) -> str:
    """The metrics of a run as a readable table (angles in degrees)."""
    lines = [
        f"plant {m['plant']}  law {m['law']}  mode {m['mode']}  bus {m.get('bus', '-')}  "
        f"rate {m['rate_hz']:g} Hz  duration {m['duration_s']:g} s",
        f"ticks {m['ticks']}/{m.get('ticks_planned', m['ticks'])}  deadline misses {m['deadline_misses']}  "
        f"held {m.get('held_ticks', 0)}  faults {len(m['faults'])}  trace {m['trace']['frames']} frames  "
        f"digest {m['trace_digest'][:16]}",
    ]
    if m.get("faults_injected"):
        lines.append(
            "faults injected: "
            + ", ".join(f"{k} {v}" for k, v in m["faults_injected"].items())
            + "; rejected: "
            + (", ".join(f"{k} {v}" for k, v in m["frames"]["rejected"].items()) or "none")
        )
    rows = [
        (
            "joint",
            "settle s",
            "overshoot deg",
            "residual pp deg",
            "ss error deg",
            "rms err deg",
            "max err >2s deg",
            "peak demand Nm",
            "peak torque Nm",
            "limit Nm",
            "bound Nm",
            "limit hit",
        ),
    ]
    for j in m["joints"]:
        rows.append(
            (
                j["name"],
                _num(j["settling_time_s"]),
                _deg(j["overshoot_rad"]),
                _deg(j["residual_pp_rad"]),
                _deg(j["steady_state_error_rad"]),
                _deg(j["rms_error_rad"]),
                _deg(j["max_error_after_2s_rad"]),
                _num(j["peak_demand_nm"], ".2f"),
                _num(j["peak_torque_nm"], ".2f"),
                _num(j["torque_limit_nm"], ".1f"),
                _num(j.get("torque_bound_nm"), ".1f"),
                "yes" if j["limit_hit"] else "no",
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for r in rows:
        lines.append("  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths))))
    if "loop" in m:
        lines.append("loop statistics (us):      p50      p99     p999      max")
        for key in ("lateness_us", "compute_us", "roundtrip_us"):
            s = m["loop"].get(key) or {}
            lines.append(f"  {key:<22}" + "".join(f"{_num(s.get(q), '.1f'):>9}" for q in ("p50", "p99", "p999", "max")))
        lines.append(f"  late commands {m.get('late_commands', 0)}")
    for f in m["faults"]:
        lines.append(f"fault: {f['reason']} at tick {f.get('tick')}: {f.get('detail', '')}")
    return "\n".join(lines)
