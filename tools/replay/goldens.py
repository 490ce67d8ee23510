"""Golden run folders in a user's repository: found, replayed, re-recorded.

A *golden* is a run folder kept under version control — its ``config.toml`` and its trace (and the
``metrics.json`` that names the trace), as ``canrig run`` writes them — under one folder of goldens
(``[tool.canrig] goldens`` in the user's ``pyproject.toml``, or ``pytest --canrig-goldens DIR``).
:func:`check` replays its trace into today's controller (:func:`~canrig.tools.replay.engine.replay_trace`)
and says whether the law's source file changed since the golden was recorded; :func:`record`
records it again from its configuration, in lockstep. The pytest plugin
(:mod:`canrig.tools.replay.pytest_plugin`) makes one test item of each golden; nothing here needs
pytest.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from canrig.runtime.errors import CanrigError

__all__ = [
    "DEFAULT_TRACE_NAME",
    "GoldenCheck",
    "GoldenError",
    "LawSource",
    "check",
    "law_source",
    "record",
    "trace_of",
]

#: File name of the trace of a golden recorded from a configuration alone (gzip-compressed candump).
DEFAULT_TRACE_NAME = "trace.log.gz"
#: The ``[run]`` key of a run's ``config.toml`` that holds the SHA-256 of a plug-in law's source file.
LAW_SOURCE_KEY = "law_source_sha256"


class GoldenError(CanrigError, ValueError):
    """A golden cannot be replayed or recorded (no trace, unreadable configuration, a failed run)."""

    exit_code = 2


def trace_of(folder: Path) -> Path | None:
    """The trace of the golden *folder*: the one its ``metrics.json`` names, else its only trace
    file (``.log``, ``.asc``, ``.blf``, ``.csv``, ``.trc``, text formats also ``.gz``), else ``None``.

    :raises GoldenError: the folder holds several traces and no ``metrics.json`` names one.
    """
    from canrig.tools.replay.suite import find_traces

    metrics = folder / "metrics.json"
    if metrics.is_file():
        try:
            name = json.loads(metrics.read_text(encoding="utf-8"))["trace"]["file"]
        except (ValueError, KeyError, TypeError, OSError):
            name = None
        if isinstance(name, str) and (folder / Path(name).name).is_file():
            return folder / Path(name).name
    traces = [p for p in find_traces(folder) if p.parent == folder]
    if len(traces) > 1:
        raise GoldenError(
            f"{folder}: {len(traces)} traces ({', '.join(p.name for p in traces)}) and no metrics.json naming "
            "one: keep one trace per golden folder"
        )
    return traces[0] if traces else None


@dataclass(frozen=True)
class LawSource:
    """A plug-in law's source file as the golden recorded it and as it is now."""

    #: The law as ``[run] law`` names it (``./my_pd.py:PD``).
    spec: str
    #: Its source file (resolved), or ``None`` if the spec names no file canrig can find.
    path: Path | None
    #: SHA-256 (hex) of the file when the golden was recorded.
    recorded_sha256: str
    #: SHA-256 (hex) of the file now, or ``None`` if it cannot be read.
    current_sha256: str | None

    @property
    def changed(self) -> bool:
        """The file is not the one the golden was recorded with."""
        return self.current_sha256 != self.recorded_sha256

    def text(self) -> str:
        """One line saying whether the law's source changed since the golden was recorded."""
        where = self.path if self.path is not None else self.spec
        if not self.changed:
            return f"law {self.spec}: source {where} unchanged since the golden was recorded"
        if self.current_sha256 is None:
            return (
                f"law {self.spec}: cannot be loaded to check its source against the recorded one "
                f"(sha256 {self.recorded_sha256[:12]})"
            )
        return (
            f"law {self.spec}: its source {where} changed since the golden was recorded "
            f"(sha256 {self.recorded_sha256[:12]} recorded, {self.current_sha256[:12]} now)"
        )


def law_source(config: Path) -> LawSource | None:
    """The plug-in law of the run *config* describes and whether its source changed, or ``None``
    for a law whose run recorded no source hash (canrig's own laws).

    The law is loaded from its recorded ``[run] law`` spec as the replay loads it
    (:func:`canrig.firmware_py.laws.registry.load_law`: a relative ``FILE.py`` from the working
    directory) and its file hashed as the run hashed it
    (:func:`canrig.firmware_py.laws.registry.source_sha256`), against the recorded
    ``[run] law_source_sha256``.

    :raises GoldenError: *config* cannot be read as TOML.
    """
    from canrig.firmware_py.laws.registry import load_law, source_file, source_sha256
    from canrig.runtime.errors import PluginError

    try:
        doc = tomllib.loads(config.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise GoldenError(f"{config}: cannot read: {exc}") from None
    run: Any = doc.get("run", {})
    recorded = run.get(LAW_SOURCE_KEY) if isinstance(run, dict) else None
    spec = run.get("law") if isinstance(run, dict) else None
    if not isinstance(recorded, str) or not recorded or not isinstance(spec, str):
        return None
    try:
        cls = load_law(spec)
    except PluginError:  # the replay reports why, in its own words
        return LawSource(spec, None, recorded, None)
    path = source_file(cls)
    return LawSource(spec, path.resolve() if path else None, recorded, source_sha256(cls) or None)


@dataclass
class GoldenCheck:
    """One golden replayed: its report (``None`` if it has no trace yet) and its law's source."""

    folder: Path
    config: Path
    trace: Path | None
    report: Any = None  # canrig.tools.replay.report.ReplayReport (imported lazily)
    law: LawSource | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def identical(self) -> bool:
        """The trace replayed identical (a golden without a trace is not)."""
        return self.report is not None and bool(self.report.identical)

    @property
    def up_to_date(self) -> bool:
        """Identical, and the law's source is the one it was recorded with."""
        return self.identical and (self.law is None or not self.law.changed)

    def text(self) -> str:
        """The replay's report (first divergence: tick, time, frame, signals), the law's source,
        or why there is nothing to replay."""
        from canrig.tools.replay.report import format_report

        lines = []
        if self.report is None:
            lines.append(f"{self.folder}: no trace (a golden is a run folder: config.toml and its trace)")
        else:
            lines.append(format_report(self.report))
        if self.law is not None and (self.law.changed or not self.identical):
            lines.append(self.law.text())
        lines.extend(self.notes)
        return "\n".join(lines)

    def summary(self) -> str:
        """One line: ``IDENTICAL ...`` / ``DIVERGED at tick ...: MESSAGE ...`` / ``no trace``."""
        if self.report is None:
            return "no trace"
        from canrig.tools.replay.report import format_report

        return format_report(self.report).splitlines()[1]


def check(folder: Path) -> GoldenCheck:
    """Replay the golden *folder* (its ``config.toml`` and trace) into today's controller.

    A plug-in law is loaded from what the run recorded (its ``[run] law``).

    :raises GoldenError: no ``config.toml``, or several traces.
    :raises canrig.tools.trace.reader.TraceError: the trace cannot be read (file, line, what).
    :raises canrig.runtime.configfile.ConfigError: the configuration is invalid (file, line, key).
    """
    from canrig.tools.replay.engine import replay_trace

    config = folder / "config.toml"
    if not config.is_file():
        raise GoldenError(f"{folder}: no config.toml (a golden is a run folder: config.toml and its trace)")
    trace = trace_of(folder)
    law = law_source(config)
    out = GoldenCheck(folder=folder, config=config, trace=trace, law=law)
    if trace is not None:
        out.report = replay_trace(trace, config)
    return out


def record(folder: Path, trace_name: str | None = None) -> Path:
    """Record the golden *folder* again from its ``config.toml``, in lockstep, and replace its
    trace, ``config.toml`` and ``metrics.json`` with the new run's (the rest of the folder stays).

    :param trace_name: the trace's file name (default: the golden's own, else
        :data:`DEFAULT_TRACE_NAME`).
    :returns: the new trace.
    :raises GoldenError: the configuration is not a lockstep run with the rig in-process (a real-time
        recording differs in its timing every time: record it by hand with ``canrig run``), or the
        run did not complete.
    :raises canrig.runtime.configfile.ConfigError: the configuration is invalid (file, line, key).
    """
    from canrig.tools.run import session
    from canrig.tools.run.config import resolve

    config = folder / "config.toml"
    resolved = resolve(config)
    run = resolved.run
    if run.mode != "lockstep" or run.rig != "inproc":
        raise GoldenError(
            f"{config}: [run] mode = {run.mode!r}, rig = {run.rig!r}: only a lockstep run with the rig in-process "
            "is re-recorded (a real-time recording differs in its timing every time); record it with "
            f"`canrig run --config {config} --out DIR` and copy its trace, config.toml and metrics.json here"
        )
    if trace_name is None:
        old = trace_of(folder)
        trace_name = old.name if old is not None else DEFAULT_TRACE_NAME
    with tempfile.TemporaryDirectory(prefix="canrig-golden-") as tmp:
        out = Path(tmp) / "run"
        outcome = session.run(resolved, out, trace_path=out / trace_name, options=session.RunOptions(plot=False))
        if outcome.exit_code != 0:
            faults = "; ".join(f"{f.get('reason')}: {f.get('detail')}" for f in outcome.metrics.get("faults", []))
            raise GoldenError(
                f"{config}: the run did not complete (exit {outcome.exit_code}{': ' + faults if faults else ''}); "
                "the golden is left as it was"
            )
        for name in (trace_name, "config.toml", "metrics.json"):
            staged = folder / f".{name}.canrig-new"
            shutil.copyfile(out / name, staged)
            os.replace(staged, folder / name)
    return folder / trace_name
