"""``canrig compare``: several laws on the same rig, their metrics side by side.

Every law runs once on the same configuration (same plant, rig, seed, duration; only ``[run] law``
differs) in lockstep, through the same function ``canrig run`` uses
(:func:`canrig.tools.run.session.run`): each writes a complete run folder under ``DIR/runs/``. With
``runs > 0`` a Monte Carlo sweep of the same laws (:func:`canrig.tools.sweep.run_sweep`) goes to
``DIR/sweep/`` and its distributions (p5/p50/p95) join the table. Outputs
(:mod:`canrig.tools.compare.table`, :mod:`canrig.tools.compare.plot`): ``compare.md``,
``compare.json`` (rewritten after every finished run, so an interrupted comparison keeps what it
did) and ``compare.png``.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from canrig.runtime.errors import CanrigError
from canrig.tools.compare.table import LawRun, compare_doc, write_outputs
from canrig.tools.run.config import Resolved, resolve

__all__ = ["CompareError", "CompareOutcome", "LawRun", "run_compare"]


class CompareError(CanrigError):
    """Bad comparison arguments (no law, a law given twice, no runs)."""

    exit_code = 2


@dataclass
class CompareOutcome:
    """What a comparison produced.

    :ivar runs: one :class:`LawRun` per law that ran, in the order given.
    :ivar sweep: the Monte Carlo summary (``sweep.json``'s document), ``None`` without ``runs``.
    """

    out_dir: Path
    doc: dict[str, Any]
    runs: list[LawRun] = field(default_factory=list)
    sweep: dict[str, Any] | None = None
    interrupted: bool = False

    @property
    def faulted(self) -> bool:
        """Any run faulted: a law's run, or any drawn plant of the Monte Carlo sweep."""
        mc = self.sweep["per_law"].values() if self.sweep else ()
        return any(r.faulted for r in self.runs) or any(e["faulted"] for e in mc)

    @property
    def exit_code(self) -> int:
        """0 every run completed, 1 a run faulted, 130 interrupted."""
        if self.interrupted:
            return 130
        return 1 if self.faulted else 0


def folder_name(index: int, law: str) -> str:
    """A run folder's name for the *index*-th law: ``1-rise-fir``, ``2-my_pd.py-PD``."""
    safe = re.sub(r"[^A-Za-z0-9_.+-]+", "-", law.replace(":", "-")).strip("-.") or "law"
    return f"{index}-{safe}"


def _stderr(text: str) -> None:
    print(f"compare: {text}", file=sys.stderr, flush=True)


def run_compare(
    out_dir: Path,
    *,
    plant: str | None = None,
    laws: tuple[str, ...],
    config: Path | None = None,
    duration_s: float | None = None,
    seed: int | None = None,
    runs: int = 0,
    sweep_seed: int = 0,
    workers: int = 2,
    note: Callable[[str], None] | None = _stderr,
    progress: Callable[[str], Callable[[int, int], None]] | None = None,
    sweep_progress: Callable[[int, int, float], None] | None = None,
    plot: bool = True,
) -> CompareOutcome:
    """Run every law of *laws* on the same lockstep rig and write ``compare.md``, ``compare.json``
    and ``compare.png`` into *out_dir* (the run folders under ``out_dir/runs/``).

    :param plant: ``[run] plant`` (default: *config*'s, else ``sea``).
    :param laws: law specs as ``canrig run --law`` takes them, at least one, each once.
    :param duration_s: ``[run] duration_s`` of every run (default: *config*'s, else 5 s).
    :param seed: ``[run] seed`` of every run (the rig's noise; default: *config*'s, else 0).
    :param runs: drawn plants of the Monte Carlo sweep (0: none).
    :param sweep_seed: seed of the sweep (``canrig sweep --seed``).
    :param workers: processes of the sweep's local pool.
    :param note: a line of progress (default: on stderr); ``None``: silent.
    :param progress: for a law's label, the tick progress callback of its run (``None``: none).
    :param sweep_progress: the sweep's progress callback (``progress(done, runs, elapsed_s)``).
    :param plot: draw ``compare.png`` and each run folder's ``plot.png`` (``canrig compare --no-plot``:
        neither).
    :raises CompareError: no law, a law given twice, ``runs < 0``.
    :raises ConfigError: a bad *config* or a law the plant does not have (checked for every law
        before anything runs).
    """
    from canrig.tools.run import session

    if not laws:
        raise CompareError("give at least one --law")
    twice = sorted({law for law in laws if laws.count(law) > 1})
    if twice:
        raise CompareError(f"--law {twice[0]} is given twice: each law runs once on the same rig")
    if runs < 0:
        raise CompareError(f"--runs {runs}: must be >= 0")
    say = note or (lambda _text: None)
    resolved = [_resolve(config, plant, law, duration_s, seed) for law in laws]
    plant = resolved[0].run.plant
    out_dir.mkdir(parents=True, exist_ok=True)
    outcome = CompareOutcome(out_dir=out_dir, doc={})
    joints: list[Any] = []
    interrupted = False
    try:
        for i, (law, res) in enumerate(zip(laws, resolved), start=1):
            say(f"{i}/{len(laws)} {law}: {res.run.ticks} ticks in lockstep")
            run_dir = out_dir / "runs" / folder_name(i, law)
            tick = progress(f"{plant}/{law}") if progress else None
            try:
                ran = session.run(res, run_dir, progress=tick, options=session.RunOptions(plot=plot))
            finally:
                close = getattr(tick, "close", None)
                if close is not None:
                    close()
            if not joints:
                joints = _joints(res)
            entry = LawRun.from_outcome(law, ran, joints)
            outcome.runs.append(entry)
            say(f"{i}/{len(laws)} {law}: {entry.status}")
            outcome.doc = compare_doc(outcome.runs, plant, res, None, base=out_dir)
            write_outputs(out_dir, outcome.doc, None)  # what finished so far survives a Ctrl-C
            if ran.result.interrupted:
                interrupted = True
                break
        if runs and not interrupted:
            outcome.sweep, interrupted = _sweep(
                out_dir, plant, laws, runs, sweep_seed, workers, config, duration_s, say, sweep_progress
            )
    except KeyboardInterrupt:  # between two runs (inside one, the run's own guard takes it)
        interrupted = True
    outcome.interrupted = interrupted
    outcome.doc = compare_doc(outcome.runs, plant, resolved[0], outcome.sweep, interrupted=interrupted, base=out_dir)
    write_outputs(out_dir, outcome.doc, joints if plot else None, outcome.runs)
    return outcome


def _resolve(config: Path | None, plant: str | None, law: str, duration_s: float | None, seed: int | None) -> Resolved:
    overrides: dict[str, Any] = {
        "plant": plant,
        "law": law,
        "mode": "lockstep",
        "rig": "inproc",
        "bus": "direct",
        "duration_s": duration_s,
        "seed": seed,
    }
    return resolve(config, overrides)


def _joints(resolved: Resolved) -> list[Any]:
    """The controlled joints and their sample columns (:class:`canrig.firmware_py.apps.JointSpec`)."""
    from canrig.firmware_py.config import build_app

    return list(build_app(resolved.controller).joints)


def _sweep(
    out_dir: Path,
    plant: str,
    laws: tuple[str, ...],
    runs: int,
    seed: int,
    workers: int,
    config: Path | None,
    duration_s: float | None,
    say: Callable[[str], None],
    progress: Callable[[int, int, float], None] | None,
) -> tuple[dict[str, Any], bool]:
    from canrig.tools.sweep import run_sweep

    say(f"Monte Carlo: {runs} drawn plants x {len(laws)} laws, seed {seed}, {workers} workers")
    done = run_sweep(
        out_dir / "sweep",
        plant=plant,
        laws=laws,
        runs=runs,
        seed=seed,
        workers=workers,
        config=config,
        duration_s=duration_s,
        progress=progress,
        note=say,
    )
    return done.summary, done.interrupted
