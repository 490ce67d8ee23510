"""canrig's pytest plugin: the golden run folders of a repository, one test item each.

Installed with canrig (entry point ``pytest11``: ``canrig``), it does nothing until goldens are
configured: ``pytest --canrig-goldens DIR``, or in the repository's ``pyproject.toml`` (the one in
pytest's rootdir)::

    [tool.canrig]
    goldens = "tests/goldens"     # relative to the pyproject.toml

Every folder under it holding a ``config.toml`` is a golden (:mod:`canrig.tools.replay.goldens`):
one test item that replays its trace into today's controller and fails with the replay's first
divergence (tick, time, frame, the signals that differ, recorded and produced) — and, for a plug-in
law, whether the law's source file changed since the golden was recorded. ``pytest
--canrig-update`` records again, from its configuration and in lockstep, each golden that does not
replay identical (or whose law's source changed, or that has no trace yet), checks that the new
trace replays identical, and lists what it rewrote at the end of the run.

When the goldens' folder lies outside the paths pytest collects by default (``testpaths``, or the
invocation folder), it is added to them; with paths on the command line it is collected only if
it lies under one of them, or if ``--canrig-goldens`` names it.

Goldens replay and record with pytest's rootdir as the working directory: a plug-in law named by
a relative file (``[run] law = "./my_pd.py:PD"``) is read from there, as ``canrig run`` reads it
from the folder it runs in.
"""

from __future__ import annotations

import os
import tomllib
import warnings
from pathlib import Path
from typing import Any

import pytest

__all__ = ["GoldenFailure", "GoldenFile", "GoldenItem", "GoldenWarning"]

_ROOT = pytest.StashKey[Path]()
#: The ``user_properties`` key of a golden's report that says it was recorded again (reports travel
#: to the process that prints the summary, also under pytest-xdist).
_RECORDED = "canrig_recorded_again"


class GoldenWarning(UserWarning):
    """A golden passed, but something about it is worth knowing (its law's source changed)."""


class GoldenFailure(Exception):
    """A golden did not replay identical: the replay's report is the message."""


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("canrig", "canrig golden replays (docs/replay.md, 'Replay tests in your own repository')")
    group.addoption(
        "--canrig-goldens",
        metavar="DIR",
        default=None,
        help="folder of golden run folders (config.toml and trace each), one test item each "
        "(default: [tool.canrig] goldens in pyproject.toml)",
    )
    group.addoption(
        "--canrig-update",
        action="store_true",
        default=False,
        help="record again, from its config.toml and in lockstep, every golden that does not replay identical",
    )


def _configured_root(config: pytest.Config) -> Path | None:
    """The goldens' folder: ``--canrig-goldens`` (relative to the invocation folder), else
    ``[tool.canrig] goldens`` of ``ROOTDIR/pyproject.toml`` (relative to it), else ``None``.

    :raises pytest.UsageError: the value is not a string, or names no folder.
    """
    given = config.getoption("canrig_goldens")
    if given is not None:
        root = Path(config.invocation_params.dir, given)
        if not root.is_dir():
            raise pytest.UsageError(f"--canrig-goldens {given}: no such folder ({root})")
        return root.resolve()
    pyproject = config.rootpath / "pyproject.toml"
    if not pyproject.is_file():
        return None
    try:
        text = pyproject.read_text(encoding="utf-8")
        tool = tomllib.loads(text).get("tool", {}).get("canrig", {})
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return None  # pytest and the build tools report a broken pyproject.toml themselves
    if not isinstance(tool, dict) or "goldens" not in tool:
        return None
    from canrig.runtime.configfile import locate

    value = tool["goldens"]
    where = f"{pyproject}:{locate(text, 'tool.canrig', 'goldens') or '?'}: [tool.canrig] goldens"
    if not isinstance(value, str) or not value:
        raise pytest.UsageError(f'{where} = {value!r}: must be a folder path (a string), e.g. "tests/goldens"')
    root = pyproject.parent / value
    if not root.is_dir():
        raise pytest.UsageError(f"{where} = {value!r}: no such folder ({root})")
    return root.resolve()


def _covered(root: Path, args: list[str], invocation_dir: Path) -> bool:
    """*root* lies under one of pytest's collection arguments (``path::name`` parts dropped)."""
    for arg in args:
        path = Path(invocation_dir, arg.split("::")[0]).resolve()
        if root == path or root.is_relative_to(path):
            return True
    return False


def pytest_configure(config: pytest.Config) -> None:
    root = _configured_root(config)
    if root is None:
        if config.getoption("canrig_update"):
            raise pytest.UsageError(
                "--canrig-update: no goldens configured (give --canrig-goldens DIR, or [tool.canrig] goldens = "
                f'"DIR" in {config.rootpath / "pyproject.toml"})'
            )
        return
    config.stash[_ROOT] = root
    explicit = config.args_source == pytest.Config.ArgsSource.ARGS
    wanted = not explicit or config.getoption("canrig_goldens") is not None
    if wanted and not _covered(root, config.args, config.invocation_params.dir):
        config.args.append(str(root))


def pytest_collect_file(file_path: Path, parent: pytest.Collector) -> pytest.Collector | None:
    root = parent.config.stash.get(_ROOT, None)
    if root is None or file_path.name != "config.toml":
        return None
    if not file_path.resolve().is_relative_to(root):
        return None
    return GoldenFile.from_parent(parent, path=file_path)


class GoldenFile(pytest.File):
    """A golden's ``config.toml``: collects the golden's one item."""

    def collect(self) -> list[pytest.Item]:
        """One :class:`GoldenItem`, named for the folder (relative to the goldens' folder)."""
        root = self.config.stash[_ROOT]
        folder = self.path.parent.resolve()
        name = folder.relative_to(root).as_posix() if folder != root else folder.name
        return [GoldenItem.from_parent(self, name=name)]


class GoldenItem(pytest.Item):
    """One golden: replayed identical, or failed with the first divergence."""

    @property
    def folder(self) -> Path:
        """The golden's run folder."""
        return self.path.parent

    def runtest(self) -> None:
        """Replay the golden (with ``--canrig-update``: record it again if it is not up to date).

        :raises GoldenFailure: it did not replay identical.
        """
        # a plug-in law's relative spec (./my_pd.py:PD) is read from the working directory, as
        # when the golden was recorded from the project's folder: replay from pytest's rootdir
        cwd = os.getcwd()
        os.chdir(self.config.rootpath)
        try:
            self._runtest()
        finally:
            os.chdir(cwd)

    def _runtest(self) -> None:
        from canrig.tools.replay.goldens import check
        from canrig.tools.trace.reader import TraceError

        update = bool(self.config.getoption("canrig_update"))
        try:
            result = check(self.folder)
        except TraceError as exc:
            if not update:
                raise
            self._rewrite(f"unreadable: {exc}")
            return
        if result.report is not None and result.report.interrupted:
            raise KeyboardInterrupt
        if result.up_to_date:
            return
        if result.identical and result.law is not None:  # same frames, another source file
            if not update:
                warnings.warn(
                    GoldenWarning(f"{self.folder}: {result.law.text()}; the replay is identical"), stacklevel=1
                )
                return
            self._rewrite(result.law.text())
            return
        if not update:
            hint = f"if the change is intended, record it again: pytest --canrig-update {self.nodeid}"
            # the verdict first: pytest's short summary shows the first line
            raise GoldenFailure(f"{self.name}: {result.summary()}\n{result.text()}\n{hint}")
        self._rewrite(result.summary() + (f"; {result.law.text()}" if result.law and result.law.changed else ""))

    def _rewrite(self, was: str) -> None:
        """Record the golden again, check that the new trace replays identical, note it for the summary."""
        from canrig.tools.replay.goldens import check, record

        trace = record(self.folder)
        again = check(self.folder)
        if not again.identical:
            raise GoldenFailure(
                f"{self.folder}: recorded again, but the new trace does not replay identical (a law that "
                f"reads the wall clock or draws unseeded random numbers records another trace each time; "
                f"`canrig check-law SPEC --plant P` says which):\n"
                f"{again.text()}"
            )
        try:
            where = trace.parent.resolve().relative_to(self.config.rootpath.resolve()).as_posix()
        except ValueError:
            where = str(trace.parent)
        self.user_properties.append(
            (_RECORDED, f"recorded again: {where}/ ({trace.name}, config.toml, metrics.json; was: {was})")
        )

    def repr_failure(self, excinfo: pytest.ExceptionInfo[BaseException], style: Any = None) -> str | Any:
        """The replay's report, or a trace or configuration error in one line; else pytest's own."""
        from canrig.runtime.errors import CanrigError

        if isinstance(excinfo.value, GoldenFailure):
            return str(excinfo.value)
        if isinstance(excinfo.value, CanrigError):  # a trace or configuration error: file, line, what
            return f"{self.folder}: {excinfo.value}"
        return super().repr_failure(excinfo, style=style)

    def reportinfo(self) -> tuple[Path, int | None, str]:
        """The golden's ``config.toml`` and ``canrig golden NAME`` (the failure's heading)."""
        return self.path, None, f"canrig golden {self.name}"


def pytest_terminal_summary(terminalreporter: Any, exitstatus: int, config: pytest.Config) -> None:
    if _ROOT not in config.stash or not config.getoption("canrig_update"):
        return
    lines = [
        value
        for reports in terminalreporter.stats.values()
        for report in reports
        for key, value in getattr(report, "user_properties", ())
        if key == _RECORDED
    ]
    terminalreporter.write_sep("-", "canrig --canrig-update")
    if not lines:
        terminalreporter.write_line("no golden recorded again")
    for line in lines:
        terminalreporter.write_line(line)
