"""Golden traces: one short recorded run per (plant, law), replayed by the test suite.

``python tests/golden.py`` lists every (plant, law) of the registries
(:data:`canrig.firmware_py.apps.APPS`, :func:`~canrig.firmware_py.laws.registry.laws_for`: every
law registered in ``canrig.laws``, an installed package's too) with the state of its golden trace
and replays each one that exists. ``python tests/golden.py --write [PLANT/LAW ...]`` records them
again (all, or the named ones): 2 s at 1 kHz in lockstep with the default configuration, into
``tests/data/traces/<plant>-<law>/`` as ``trace.log.gz`` (candump format, gzip-compressed),
``config.toml`` and ``metrics.json``.

Two more golden traces are not lockstep and are not recorded by ``--write`` without names, because
a real-time recording differs in its timing every time it is made (record them by name):

- ``sea-rise-fir-realtime``: 2 s of real time at 1 kHz with the rig as a process over a
  python-can-remote bus, the drive delaying 1 % of its encoder frames (``delay=0.01:2@ENCODERS_1``),
  so the trace holds held ticks, skipped ticks (SYNC counter jumps) and stale feedback;
- ``sea-rise-fir-hil``: hardware in the loop (:mod:`canrig.tools.measure.hil`): a standalone
  ``canrig rig`` on a python-can-remote bus and ``canrig run --rig none`` in real time at 500 Hz
  for 2 s, its own trace (``trace.log.gz``) and ``python -m can.logger``'s trace of the same bus
  (``can-logger.log.gz``), both replayed with the run's ``config.toml``.

Regenerating is an explicit, reviewed act, never a side effect of a test run: do it when a change
of behaviour is intended (a new law, a deliberate change to a law, planner, estimator, the loop or
the DBC) and say so in the commit; never to make a failing replay pass.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

from helpers import NO_PLOT

from canrig.firmware_py.apps import APPS
from canrig.firmware_py.laws.registry import laws_for

__all__ = [
    "EXTRAS",
    "GOLDEN_DIR",
    "GOLDEN_DURATION_S",
    "LOGGER_TRACE_NAME",
    "TRACE_NAME",
    "golden_dir",
    "golden_traces",
    "main",
    "pairs",
    "record",
    "record_extra",
]

#: Where the golden traces live.
GOLDEN_DIR = Path(__file__).resolve().parent.parent / "tests" / "data" / "traces"
#: Length of a golden run (s).
GOLDEN_DURATION_S = 2.0
#: File name of a golden trace inside its folder.
TRACE_NAME = "trace.log.gz"
#: A third node's trace of the same run (``python -m can.logger``), where a golden has one.
LOGGER_TRACE_NAME = "can-logger.log.gz"
#: The real-time golden traces by folder name (module docstring): their ``[run]`` settings.
EXTRAS: dict[str, dict] = {
    "sea-rise-fir-realtime": {
        "plant": "sea",
        "law": "rise-fir",
        "mode": "realtime",
        "rate_hz": 1000.0,
        "duration_s": GOLDEN_DURATION_S,
        "faults": ["delay=0.01:2@ENCODERS_1"],
    },
    "sea-rise-fir-hil": {
        "plant": "sea",
        "law": "rise-fir",
        "mode": "realtime",
        "rate_hz": 500.0,
        "duration_s": GOLDEN_DURATION_S,
    },
}


def pairs() -> list[tuple[str, str]]:
    """Every (plant, law) the registries offer."""
    return [(plant, law) for plant in sorted(APPS) for law in laws_for(plant)]


def golden_dir(plant: str, law: str, root: Path = GOLDEN_DIR) -> Path:
    """The folder of the golden trace of (*plant*, *law*)."""
    return root / f"{plant}-{law}"


def record(plant: str, law: str, root: Path = GOLDEN_DIR) -> Path:
    """Run (*plant*, *law*) for :data:`GOLDEN_DURATION_S` and store trace, config and metrics.

    :returns: the golden folder.
    """
    from canrig.tools.run import session
    from canrig.tools.run.config import resolve

    # recorded on python-can's own virtual bus (the reference transport; the direct bus gives the
    # same trace_digest, tests/test_directbus.py), so re-recording unchanged behaviour stays byte-identical
    resolved = resolve(None, {"plant": plant, "law": law, "duration_s": GOLDEN_DURATION_S, "bus": "virtual"})
    dest = golden_dir(plant, law, root)
    with tempfile.TemporaryDirectory(prefix="canrig-golden-") as tmp:
        out = Path(tmp)
        outcome = session.run(resolved, out, trace_path=out / TRACE_NAME, options=NO_PLOT)
        if outcome.exit_code != 0:
            raise RuntimeError(f"{plant}/{law}: the golden run did not complete (exit {outcome.exit_code})")
        dest.mkdir(parents=True, exist_ok=True)
        for name in (TRACE_NAME, "config.toml", "metrics.json"):
            shutil.copyfile(out / name, dest / name)
    return dest


def record_extra(name: str, root: Path = GOLDEN_DIR) -> Path:
    """Record the real-time golden trace *name* (one of :data:`EXTRAS`) into its folder.

    :raises RuntimeError: the recording has no deadline miss, or did not complete.
    """
    from canrig.tools.measure.hil import hil_run
    from canrig.tools.run import session
    from canrig.tools.run.config import resolve

    overrides = EXTRAS[name]
    dest = root / name
    with tempfile.TemporaryDirectory(prefix="canrig-golden-") as tmp:
        out = Path(tmp) / "run"
        if name.endswith("-hil"):
            bench = hil_run(
                overrides, out, trace_path=out / TRACE_NAME, logger_traces=[out / LOGGER_TRACE_NAME], rig_sched_fifo=10
            )
            outcome = bench.outcome
        else:
            outcome = session.run(resolve(None, overrides), out, trace_path=out / TRACE_NAME, options=NO_PLOT)
        m = outcome.metrics
        if outcome.exit_code != 0:
            raise RuntimeError(f"{name}: the golden run did not complete (exit {outcome.exit_code}): {m['faults']}")
        if not m["deadline_misses"] and name.endswith("-realtime"):
            raise RuntimeError(f"{name}: the recording missed no deadline; record it again")
        dest.mkdir(parents=True, exist_ok=True)
        for old in dest.iterdir():
            old.unlink()
        for f in (TRACE_NAME, LOGGER_TRACE_NAME, "config.toml", "metrics.json"):
            if (out / f).is_file():
                shutil.copyfile(out / f, dest / f)
    return dest


def golden_traces(root: Path = GOLDEN_DIR) -> list[Path]:
    """Every golden trace file under *root* (the run's own, and a third node's where there is one)."""
    out = []
    for folder in sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []:
        for name in (TRACE_NAME, LOGGER_TRACE_NAME):
            if (folder / name).is_file():
                out.append(folder / name)
    return out


def _select(names: list[str], write: bool) -> list[str]:
    """Golden folder names: every pair's (and, unless writing, every real-time one) by default."""
    known = {f"{plant}/{law}": f"{plant}-{law}" for plant, law in pairs()}
    if not names:
        return list(known.values()) + ([] if write else list(EXTRAS))
    chosen = []
    for name in names:
        if name in EXTRAS:
            chosen.append(name)
        elif name in known:
            chosen.append(known[name])
        else:
            raise SystemExit(
                f"python tests/golden.py: unknown golden trace {name!r} (known: {', '.join([*known, *EXTRAS])})"
            )
    return chosen


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python tests/golden.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--write", action="store_true", help="record the golden traces again (reviewed changes only)")
    p.add_argument("--dir", type=Path, default=GOLDEN_DIR, help=f"golden folder (default {GOLDEN_DIR})")
    p.add_argument(
        "names",
        nargs="*",
        metavar="NAME",
        help=f"PLANT/LAW or a real-time golden ({', '.join(EXTRAS)}); default: every pair "
        "(and, without --write, every real-time golden too)",
    )
    args = p.parse_args(argv)
    from canrig.tools.replay import format_report, replay_trace

    status = 0
    for name in _select(args.names, args.write):
        folder = args.dir / name
        if args.write:
            plant, _, law = name.partition("-")
            dest = record_extra(name, args.dir) if name in EXTRAS else record(plant, law, args.dir)
            print(f"{name}: recorded {dest / TRACE_NAME} ({(dest / TRACE_NAME).stat().st_size} bytes)")
            continue
        traces = [folder / n for n in (TRACE_NAME, LOGGER_TRACE_NAME) if (folder / n).is_file()]
        if not traces:
            hint = name if name in EXTRAS else name.replace("-", "/", 1)
            print(f"{name}: no golden trace ({folder / TRACE_NAME}); record one with --write {hint}")
            status = 1
            continue
        for trace in traces:
            report = replay_trace(trace, folder / "config.toml")
            head = format_report(report).splitlines()[1]
            print(f"{name}{'' if trace.name == TRACE_NAME else ' (' + trace.name + ')'}: {head}")
            status = max(status, report.exit_code)
    return status


if __name__ == "__main__":
    sys.exit(main())
