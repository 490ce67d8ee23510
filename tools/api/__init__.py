"""canrig from Python: the calls a notebook needs, the same functions the ``canrig`` command runs.

::

    import canrig

    a = canrig.run(law="rise-fir", duration_s=3)        # canrig run --law rise-fir --duration 3
    a.metrics["joints"][0]["settling_time_s"]             # metrics.json, as a dict
    a.samples["t_s"], a.samples["q_rad"]                  # samples.csv, one numpy array per column
    canrig.replay(a.out_dir / "trace.log").identical      # canrig replay
    canrig.sweep(laws=("rise-fir", "rise-zvdd"), runs=20) # canrig sweep
    canrig.compare("rise-fir", "sgc", duration_s=3)       # canrig compare

Every call writes what its command writes (a run folder, a sweep or comparison folder; by default
under ``runs/`` of the working directory, as the command does) and returns what the command
prints, as objects. A law is named as ``--law`` names it: a registered name or ``FILE.py:CLASS``
/ ``MODULE:CLASS``. Errors are raised, not printed: :class:`canrig.runtime.configfile.ConfigError`
(naming file, line and key) for a bad configuration or law, ``OSError`` when a bus or a process
cannot start; every exception canrig raises on purpose is a :class:`canrig.runtime.errors.CanrigError`.

Nothing heavy is imported by ``import canrig`` (no numpy, matplotlib or controller): each call
imports what it runs when it is called. The page "Python API" of the documentation shows a
notebook-style session.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

    from canrig.tools.compare import CompareOutcome
    from canrig.tools.replay.report import ReplayReport
    from canrig.tools.sweep import SweepOutcome

__all__ = ["RunResult", "compare", "replay", "run", "sweep"]


@dataclass(frozen=True)
class RunResult:
    """A finished run (:func:`run`).

    :ivar out_dir: its run folder (``metrics.json``, ``trace.log``, ``config.toml``,
        ``samples.csv``, ``plot.png``).
    :ivar metrics: ``metrics.json`` as a dict (keys: :ref:`metrics-keys`).
    :ivar samples: ``samples.csv`` by column: name -> numpy array of float64, one value per tick
        (columns: :ref:`run-folder-files`).
    :ivar exit_code: what ``canrig run`` would exit with: 0 success, 1 faulted, 2 refused by a
        pre-flight check, 130 interrupted.
    """

    out_dir: Path
    metrics: dict[str, Any]
    samples: dict[str, np.ndarray]
    exit_code: int

    @property
    def completed(self) -> bool:
        """The run did every tick without a fault."""
        return bool(self.metrics["completed"])

    @property
    def columns(self) -> tuple[str, ...]:
        """The sample columns, in ``samples.csv`` order."""
        return tuple(self.samples)


def run(
    law: str | None = None,
    plant: str | None = None,
    *,
    config: str | Path | None = None,
    out: str | Path | None = None,
    duration_s: float | None = None,
    seed: int | None = None,
    trace: str | Path | None = None,
    plot: bool = True,
    **run_keys: Any,
) -> RunResult:
    """Run one experiment, as ``canrig run`` does, and return its metrics and samples.

    :param law: ``[run] law``: a registered name or ``FILE.py:CLASS`` / ``MODULE:CLASS`` (default:
        *config*'s, else the plant's first law).
    :param plant: ``[run] plant`` (default: *config*'s, else ``sea``).
    :param config: a configuration file (TOML), e.g. a run's ``config.toml``; the arguments
        override its ``[run]`` table as ``canrig run``'s flags do.
    :param out: the run folder (default ``runs/<plant>-<law>-<UTC time>/``).
    :param duration_s: ``[run] duration_s`` (s).
    :param seed: ``[run] seed``.
    :param trace: the trace file, its format by suffix (default ``out/trace.log``).
    :param plot: draw ``plot.png`` into the run folder (``False``: ``canrig run --no-plot``).
    :param run_keys: any other ``[run]`` key: ``mode="realtime"``, ``rig="process"``,
        ``rate_hz=500``, ``faults=("drop=0.01",)``, ...
    :raises canrig.runtime.configfile.ConfigError: a bad configuration, key or law.
    :raises OSError: a bus or a child process cannot start.
    """
    import numpy as np

    from canrig.tools.run import session
    from canrig.tools.run.config import resolve

    overrides = {"law": law, "plant": plant, "duration_s": duration_s, "seed": seed, **run_keys}
    resolved = resolve(config, overrides)
    out_dir = Path(out) if out is not None else _default_dir(resolved.run.plant, resolved.run.law)
    outcome = session.run(
        resolved,
        out_dir,
        trace_path=Path(trace) if trace is not None else None,
        options=session.RunOptions(plot=plot),
    )
    rows = outcome.result.rows
    columns = tuple(outcome.result.columns)
    table = np.asarray(rows, dtype=float) if len(rows) else np.zeros((0, len(columns)))
    samples = {name: table[:, i].copy() for i, name in enumerate(columns)}
    return RunResult(out_dir=outcome.out_dir, metrics=outcome.metrics, samples=samples, exit_code=outcome.exit_code)


def replay(trace: str | Path, config: str | Path | None = None, *, all_divergences: bool = False) -> ReplayReport:
    """Replay *trace* into a fresh controller, as ``canrig replay`` does.

    :param config: the configuration (default: ``STEM.toml`` or ``config.toml`` beside *trace*).
    :returns: the report: ``identical``, ``exit_code``, ``divergences`` (the first, or all with
        *all_divergences*); :func:`canrig.tools.replay.format_report` gives ``canrig replay``'s text.
    :raises canrig.tools.trace.reader.TraceError: the trace cannot be read.
    :raises canrig.tools.replay.ReplaySetupError: no configuration found.
    """
    from canrig.tools.replay import replay_trace

    return replay_trace(trace, config, all_divergences=all_divergences)


def sweep(
    plant: str = "sea",
    laws: tuple[str, ...] | list[str] | None = None,
    *,
    runs: int = 100,
    seed: int = 0,
    out: str | Path | None = None,
    workers: int = 2,
    cluster: str | None = None,
    config: str | Path | None = None,
    duration_s: float | None = None,
    plot: bool = True,
    cluster_timeout_s: float = 10.0,
) -> SweepOutcome:
    """A Monte Carlo sweep, as ``canrig sweep`` does: *runs* plants drawn from the plant's
    uncertainty, every law on each.

    :param laws: law specs (default: the plant's first law).
    :param out: the sweep folder (default ``runs/<plant>-sweep-<UTC time>/``).
    :returns: ``summary`` (``sweep.json``: per law p5/p50/p95 of the residual vibration, settling
        time and peak torque), ``rows`` (``runs.csv``, one dict per run and law).
    :param cluster_timeout_s: how long to keep trying to reach a remote *cluster*'s scheduler (s).
    :raises canrig.tools.sweep.SweepError: a law of another plant, ``runs < 1``, ``cluster_timeout_s <= 0``.
    :raises canrig.tools.sweep.ClusterError: the Dask cluster cannot be used.
    """
    from canrig.tools.sweep import run_sweep

    if laws is None:
        from canrig.firmware_py.apps import default_law

        laws = (default_law(plant),)
    out_dir = Path(out) if out is not None else _default_dir(plant, "sweep")
    return run_sweep(
        out_dir,
        plant=plant,
        laws=tuple(laws),
        runs=runs,
        seed=seed,
        workers=workers,
        cluster=cluster,
        cluster_timeout_s=cluster_timeout_s,
        config=Path(config) if config is not None else None,
        duration_s=duration_s,
        plot=plot,
    )


def compare(
    *laws: str,
    plant: str | None = None,
    out: str | Path | None = None,
    config: str | Path | None = None,
    duration_s: float | None = None,
    seed: int | None = None,
    runs: int = 0,
    sweep_seed: int = 0,
    workers: int = 2,
    plot: bool = True,
    progress: bool = False,
) -> CompareOutcome:
    """Every law in *laws* on the same lockstep rig, as ``canrig compare`` does.

    :param out: the comparison folder (default ``runs/<plant>-compare-<UTC time>/``).
    :param seed: ``[run] seed`` of every run; *sweep_seed* seeds the Monte Carlo of *runs* plants.
    :param progress: progress lines on stderr.
    :returns: ``doc`` (``compare.json``), ``runs`` (per law: ``metrics``, ``curves``),
        ``sweep``, ``exit_code``.
    :raises canrig.tools.compare.CompareError: no law, a law given twice.
    :raises canrig.runtime.configfile.ConfigError: a bad configuration or law.
    """
    from canrig.tools.compare import run_compare

    out_dir = Path(out) if out is not None else _default_dir(plant or "sea", "compare")
    return run_compare(
        out_dir,
        plant=plant,
        laws=tuple(laws),
        config=Path(config) if config is not None else None,
        duration_s=duration_s,
        seed=seed,
        runs=runs,
        sweep_seed=sweep_seed,
        workers=workers,
        note=(lambda s: print(f"compare: {s}", file=sys.stderr)) if progress else None,
        plot=plot,
    )


def _default_dir(plant: str, what: str) -> Path:
    """``runs/<plant>-<what>-<UTC time>/``, *what* made a folder name (a law spec holds ``/`` and ``:``)."""
    import re

    from canrig.tools.run.folder import default_run_dir

    return default_run_dir(plant, re.sub(r"[^A-Za-z0-9_.+-]+", "-", what).strip("-.") or "run")
