"""Golden traces: one short recorded run per (plant, law), replayed by the test suite.

``python -m tools.golden`` lists every (plant, law) of the registries (:data:`firmware_py.apps.APPS`,
:func:`~firmware_py.apps.laws_for`) with the state of its golden trace and replays each one that
exists. ``python -m tools.golden --write [PLANT/LAW ...]`` records them again (all, or the named
ones): 2 s at 1 kHz in lockstep with the default configuration, into
``tests/data/traces/<plant>-<law>/`` as ``trace.log.gz`` (candump format, gzip-compressed),
``config.toml`` and ``metrics.json``.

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

from firmware_py.apps import APPS, laws_for

__all__ = ["GOLDEN_DIR", "GOLDEN_DURATION_S", "TRACE_NAME", "pairs", "golden_dir", "record", "main"]

#: Where the golden traces live.
GOLDEN_DIR = Path(__file__).resolve().parent.parent / "tests" / "data" / "traces"
#: Length of a golden run (s).
GOLDEN_DURATION_S = 2.0
#: File name of a golden trace inside its folder.
TRACE_NAME = "trace.log.gz"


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
    from tools import session
    from tools.runconfig import resolve

    resolved = resolve(None, {"plant": plant, "law": law, "duration_s": GOLDEN_DURATION_S})
    dest = golden_dir(plant, law, root)
    with tempfile.TemporaryDirectory(prefix="canrig-golden-") as tmp:
        out = Path(tmp)
        outcome = session.run(resolved, out, trace_path=out / TRACE_NAME)
        if outcome.exit_code != 0:
            raise RuntimeError(f"{plant}/{law}: the golden run did not complete (exit {outcome.exit_code})")
        dest.mkdir(parents=True, exist_ok=True)
        for name in (TRACE_NAME, "config.toml", "metrics.json"):
            shutil.copyfile(out / name, dest / name)
    return dest


def _select(names: list[str]) -> list[tuple[str, str]]:
    known = pairs()
    if not names:
        return known
    chosen = []
    for name in names:
        plant, _, law = name.partition("/")
        if (plant, law) not in known:
            raise SystemExit(f"python -m tools.golden: unknown PLANT/LAW {name!r} "
                             f"(known: {', '.join(f'{p}/{w}' for p, w in known)})")
        chosen.append((plant, law))
    return chosen


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tools.golden", description=__doc__.split("\n\n")[0])
    p.add_argument("--write", action="store_true", help="record the golden traces again (reviewed changes only)")
    p.add_argument("--dir", type=Path, default=GOLDEN_DIR, help=f"golden folder (default {GOLDEN_DIR})")
    p.add_argument("pairs", nargs="*", metavar="PLANT/LAW", help="only these (default: every pair)")
    args = p.parse_args(argv)
    from tools.replay import format_report, replay_trace

    status = 0
    for plant, law in _select(args.pairs):
        if args.write:
            dest = record(plant, law, args.dir)
            print(f"{plant}/{law}: recorded {dest / TRACE_NAME} ({(dest / TRACE_NAME).stat().st_size} bytes)")
            continue
        trace = golden_dir(plant, law, args.dir) / TRACE_NAME
        if not trace.is_file():
            print(f"{plant}/{law}: no golden trace ({trace}); record one with --write {plant}/{law}")
            status = 1
            continue
        report = replay_trace(trace)
        head = format_report(report).splitlines()[1]
        print(f"{plant}/{law}: {head}")
        status = max(status, report.exit_code)
    return status


if __name__ == "__main__":
    sys.exit(main())
