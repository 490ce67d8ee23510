"""Running the report's plan: independent lockstep runs, up to *workers* at a time.

Each run happens in a worker process (the machine has 2 cores), writes its own run folder and
returns its metrics; the samples are read back from ``samples.csv`` when the figures are drawn.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from canrig.tools.report.plan import RunSpec

__all__ = ["RunRecord", "execute", "load_samples"]


@dataclass
class RunRecord:
    """A finished run of the report."""

    spec: RunSpec
    out_dir: Path
    metrics: dict[str, Any]
    exit_code: int
    elapsed_s: float


def _run_one(spec: RunSpec, out_dir: str) -> tuple[dict[str, Any], int, float]:
    """Worker: resolve the spec's configuration and run it (importable, so it pickles)."""
    import tomli_w

    from canrig.tools.run import session
    from canrig.tools.run.config import resolve

    t0 = time.monotonic()
    fd, path = tempfile.mkstemp(suffix=".toml", prefix="canrig-report-")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(tomli_w.dumps(spec.doc()))
        outcome = session.run(resolve(path), Path(out_dir))
    finally:
        os.unlink(path)
    return outcome.metrics, outcome.exit_code, time.monotonic() - t0


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def execute(
    specs: Sequence[RunSpec], root: Path, *, workers: int = 2, progress: Callable[[str], None] | None = _say
) -> dict[str, RunRecord]:
    """Run every spec into ``root/<name>/``; returns the records by name, in plan order.

    :param workers: parallel processes (1: run in this process).
    :param progress: called with one line per finished run (``None``: silent).
    """
    root.mkdir(parents=True, exist_ok=True)
    done: dict[str, RunRecord] = {}
    t0 = time.monotonic()
    total = len(specs)

    def report(spec: RunSpec, metrics: dict[str, Any], code: int, elapsed: float) -> None:
        done[spec.name] = RunRecord(spec, root / spec.name, metrics, code, elapsed)
        if progress is not None:
            status = "ok" if code == 0 else f"exit {code}"
            progress(
                f"[{len(done):>2}/{total}] {spec.name:<28} {elapsed:5.1f} s  {status}"
                f"   (total {time.monotonic() - t0:5.1f} s)"
            )

    if workers <= 1:
        for spec in specs:
            report(spec, *_run_one(spec, str(root / spec.name)))
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(_run_one, spec, str(root / spec.name)): spec for spec in specs}
            for fut in as_completed(futures):
                report(futures[fut], *fut.result())
    return {s.name: done[s.name] for s in specs}


def load_samples(run_dir: Path) -> dict[str, np.ndarray]:
    """``samples.csv`` of a run folder as columns (name -> array)."""
    path = run_dir / "samples.csv"
    with open(path, encoding="utf-8") as fh:
        names = fh.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {n: data[:, i] for i, n in enumerate(names)}
