"""``python -m canrig.tools.bench.replaycheck``: does the replay cry wolf on another logger's trace?

Runs the hardware-in-the-loop bench (:func:`canrig.tools.measure.hil.hil_run`: a bus server, a
flagless standalone rig, ``python -m can.logger`` recording the bus, ``canrig run --rig none
--mode realtime``) ``--runs`` times, optionally beside ``--hogs`` CPU-burning processes, and
replays each can.logger trace twice: with the run's own configuration (an unchanged controller:
IDENTICAL, or AMBIGUOUS where the trace cannot say whether a frame was in time; DIVERGED would be
the replay crying wolf), and with ``[controller.rise] beta`` changed by 1 % (a changed controller:
it must be DIVERGED). Prints one line per run and a summary; exit status 0 when no unchanged
replay diverged and every changed one did, 1 otherwise. Every process it starts is stopped by its
PID. The runs' timing depends on the machine: print ``python -m canrig.tools.stallprobe`` beside.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import tomllib
from pathlib import Path

from canrig.tools.measure.hil import hil_run
from canrig.tools.replay import replay_trace
from canrig.tools.replay.report import ReplayReport
from canrig.tools.run.config import write_config
from canrig.tools.run.procs import Children

__all__ = ["check_run", "main"]

_HOG = "while True: pass"


def _changed(config: Path, dst: Path, factor: float) -> Path:
    """A copy of the run's *config* with ``[controller.rise] beta`` times *factor*."""
    doc = tomllib.loads(config.read_text())
    doc["controller"]["rise"]["beta"] *= factor
    write_config(doc, dst)
    return dst


def _say(r: ReplayReport) -> str:
    """The replay's verdict in a few words."""
    if r.result == "diverged":
        return f"DIVERGED at tick {r.divergences[0].expected_tick}"
    if r.result == "ambiguous":
        return f"AMBIGUOUS at tick {r.ambiguous_at}"
    return r.result.upper()


def check_run(out: Path, rate_hz: float, duration_s: float, factor: float = 1.01) -> dict[str, object]:
    """One HIL run recorded by can.logger, replayed unchanged and with the gain changed by *factor*."""
    log = out / "can-logger.log"
    got = hil_run(
        {"mode": "realtime", "rate_hz": rate_hz, "duration_s": duration_s}, out / "run", logger_traces=[log],
        rig_sched_fifo=10,
    )  # fmt: skip
    m = got.outcome.metrics
    cfg = out / "run" / "config.toml"
    same = replay_trace(log, cfg)
    changed = replay_trace(log, _changed(cfg, out / "beta-x1.01.toml", factor))
    return {
        "ticks": m["ticks"],
        "misses": m.get("deadline_misses"),
        "faults": [f["reason"] for f in m["faults"]],
        "unchanged": same.result,
        "unchanged_text": _say(same),
        "changed": changed.result,
        "changed_text": _say(changed),
    }


def _description() -> str:
    """The module docstring without its command name, for ``--help``."""
    text = (__doc__ or "").split(": ", 1)[1]
    return text[:1].upper() + text[1:]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m canrig.tools.bench.replaycheck",
        description=_description(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--runs", type=int, default=10, metavar="N", help="HIL runs (default %(default)s)")
    p.add_argument("--rate", type=float, default=500.0, metavar="HZ", help="control rate (default %(default)g Hz)")
    p.add_argument("--duration", type=float, default=3.0, metavar="S", help="each run's length (default %(default)g s)")
    p.add_argument("--hogs", type=int, default=0, metavar="N", help="CPU-burning processes beside the runs (default 0)")
    p.add_argument("--out", type=Path, metavar="DIR", help="keep the run folders here (default: a temporary folder)")
    args = p.parse_args(argv)
    if args.runs < 1:
        p.error(f"--runs {args.runs}: must be at least 1")
    if args.hogs < 0:
        p.error(f"--hogs {args.hogs}: must be 0 or more")
    root = args.out or Path(tempfile.mkdtemp(prefix="canrig-replaycheck-"))
    root.mkdir(parents=True, exist_ok=True)
    print(f"run folders under {root}", flush=True)
    hogs = Children()
    cried = missed = 0
    try:
        for i in range(args.hogs):
            hogs.start(f"hog {i + 1}", [sys.executable, "-c", _HOG], root / f"hog-{i + 1}.log")
        for n in range(1, args.runs + 1):
            r = check_run(root / f"run-{n:02d}", args.rate, args.duration)
            cried += r["unchanged"] == "diverged"
            missed += r["changed"] != "diverged"
            print(
                f"run {n:2d}: {r['ticks']} ticks, {r['misses']} misses, faults {r['faults'] or 'none'}; can.logger "
                f"trace: unchanged {r['unchanged_text']}, beta x1.01 {r['changed_text']}",
                flush=True,
            )
    finally:
        hogs.stop_all()
    print(
        f"{args.runs} runs beside {args.hogs} hogs: unchanged controller DIVERGED {cried} times, "
        f"changed controller not DIVERGED {missed} times",
        flush=True,
    )
    return 0 if not cried and not missed else 1


if __name__ == "__main__":
    sys.exit(main())
