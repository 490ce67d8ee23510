"""canrig's pytest plugin (canrig.tools.replay.pytest_plugin) in a user's repository.

Each scenario is a temporary project (a ``pyproject.toml`` with ``[tool.canrig] goldens``, golden run
folders recorded here by a short lockstep run) tested by pytest in a subprocess, as a user runs it:
the goldens pass; a changed gain fails naming the tick and the trace line of the first frame that
differs (found here independently, by diffing against a recording with the changed gain); ``pytest
--canrig-update`` records it again and the next run passes. And in canrig's own test run the
plugin is loaded and does nothing.
"""

from __future__ import annotations

import gzip
import os
import shutil
import subprocess
import sys
from importlib.metadata import entry_points
from pathlib import Path

import pytest
from helpers import NO_PLOT

from canrig.tools.replay import pytest_plugin
from canrig.tools.replay.goldens import GoldenError, record, trace_of
from canrig.tools.run import session
from canrig.tools.run.config import resolve

#: Length of the goldens recorded here (s): long enough for the gain change to show, short to replay.
DURATION_S = 0.3
TRACE = "trace.log.gz"


def _record(dest: Path, overrides: dict, config: Path | None = None) -> Path:
    outcome = session.run(
        resolve(config, {"duration_s": DURATION_S, **overrides}), dest, trace_path=dest / TRACE, options=NO_PLOT
    )
    assert outcome.exit_code == 0, outcome.metrics["faults"]
    return dest


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> dict[str, Path]:
    """Two run folders, recorded once: the SEA with rise-fir and the arm with tanh."""
    root = tmp_path_factory.mktemp("recorded")
    return {
        "sea": _record(root / "sea", {"plant": "sea", "law": "rise-fir"}),
        "arm": _record(root / "arm", {"plant": "arm2", "law": "tanh"}),
    }


def _project(tmp_path: Path, recorded: dict[str, Path], goldens: str = "tests/goldens") -> Path:
    proj = tmp_path / "proj"
    (proj / "tests").mkdir(parents=True)
    (proj / "pyproject.toml").write_text(f'[project]\nname = "user-laws"\n\n[tool.canrig]\ngoldens = "{goldens}"\n')
    for name, folder in recorded.items():
        shutil.copytree(folder, proj / goldens / name)
    return proj


def _pytest(proj: Path, *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    env["COLUMNS"] = "250"  # the short test summary's lines in full
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "no:randomly", "-p", "no:cacheprovider", "-rA", *args],
        cwd=proj,
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )


def _lines(trace: Path) -> list[str]:
    with gzip.open(trace, "rt") as fh:
        return fh.read().splitlines()


def _first_difference(old: Path, new: Path) -> tuple[int, int, str]:
    """Line (1-based), tick and recorded frame of the first line where two traces differ."""
    a, b = _lines(old), _lines(new)
    n = next(i for i, (x, y) in enumerate(zip(a, b)) if x != y)
    tick = sum(1 for line in a[: n + 1] if " 080#" in line) - 1  # SYNC frames up to it, from tick 0
    return n + 1, tick, a[n].split()[2]


def test_two_goldens_pass_then_a_gain_change_fails_at_its_tick_then_update_passes(tmp_path, recorded):
    proj = _project(tmp_path, recorded)
    first = _pytest(proj, "-v")
    assert first.returncode == 0, first.stdout + first.stderr
    assert "tests/goldens/sea/config.toml::sea PASSED" in first.stdout
    assert "tests/goldens/arm/config.toml::arm PASSED" in first.stdout
    assert "2 passed" in first.stdout

    config = proj / "tests/goldens/sea/config.toml"
    config.write_text(config.read_text().replace("l1 = 5.0", "l1 = 6.0"))
    # where the first frame differs, independently: the same run recorded with the changed gain
    changed = _record(tmp_path / "changed", {}, config)
    line, tick, frame = _first_difference(proj / "tests/goldens/sea" / TRACE, changed / TRACE)

    failed = _pytest(proj)
    assert failed.returncode == 1, failed.stdout + failed.stderr
    assert "1 failed, 1 passed" in failed.stdout
    assert f"FAILED tests/goldens/sea/config.toml::sea - sea: DIVERGED at tick {tick} " in failed.stdout
    assert f"{TRACE}:{line}, stamped" in failed.stdout  # the recorded frame's line in the trace
    assert frame in failed.stdout and "TORQUE_COMMAND_1 differs in values (target_torque" in failed.stdout
    assert "pytest --canrig-update tests/goldens/sea/config.toml::sea" in failed.stdout
    assert "Traceback" not in failed.stdout

    updated = _pytest(proj, "--canrig-update")
    assert updated.returncode == 0, updated.stdout + updated.stderr
    assert f"recorded again: tests/goldens/sea/ ({TRACE}, config.toml, metrics.json; was: DIVERGED at tick {tick} " in (
        updated.stdout
    )
    assert "recorded again: tests/goldens/arm/" not in updated.stdout  # identical: left alone
    assert _lines(proj / "tests/goldens/sea" / TRACE) == _lines(changed / TRACE)
    assert (proj / "tests/goldens/arm" / TRACE).read_bytes() == (recorded["arm"] / TRACE).read_bytes()

    again = _pytest(proj)
    assert again.returncode == 0 and "2 passed" in again.stdout, again.stdout + again.stderr


def test_a_golden_without_trace_or_with_a_broken_one_fails_in_one_line_and_update_records_it(tmp_path, recorded):
    proj = _project(tmp_path, {"sea": recorded["sea"]})
    new = proj / "tests/goldens/new"
    new.mkdir()
    shutil.copyfile(recorded["arm"] / "config.toml", new / "config.toml")  # a configuration alone
    broken = proj / "tests/goldens/sea" / TRACE
    lines = _lines(broken)
    lines[40] = "(0.000100) canrig 2Z1#0000 T"
    with gzip.open(broken, "wt") as fh:
        fh.write("\n".join(lines) + "\n")

    failed = _pytest(proj)
    assert failed.returncode == 1 and "2 failed" in failed.stdout, failed.stdout + failed.stderr
    assert f"{new}: no trace (a golden is a run folder: config.toml and its trace)" in failed.stdout
    assert f"{broken}:41:" in failed.stdout  # the trace error names file and line
    assert "Traceback" not in failed.stdout

    updated = _pytest(proj, "--canrig-update")
    assert updated.returncode == 0, updated.stdout + updated.stderr
    assert "recorded again: tests/goldens/new/" in updated.stdout
    assert "recorded again: tests/goldens/sea/" in updated.stdout
    assert trace_of(new) == new / TRACE
    assert _pytest(proj).returncode == 0


def test_goldens_outside_testpaths_are_collected_unless_paths_are_given(tmp_path, recorded):
    proj = _project(tmp_path, recorded, goldens="goldens")
    with open(proj / "pyproject.toml", "a") as fh:
        fh.write('\n[tool.pytest.ini_options]\ntestpaths = ["tests"]\n')
    (proj / "tests/test_law.py").write_text("def test_law():\n    assert True\n")
    every = _pytest(proj, "--co", "-q")
    assert every.returncode == 0, every.stdout + every.stderr
    assert "goldens/arm/config.toml::arm" in every.stdout and "tests/test_law.py::test_law" in every.stdout
    assert "3 tests collected" in every.stdout
    one = _pytest(proj, "--co", "-q", "tests/test_law.py")
    assert "1 test collected" in one.stdout and "goldens" not in one.stdout
    named = _pytest(proj, "--co", "-q", "tests/test_law.py", "--canrig-goldens", "goldens")
    assert "3 tests collected" in named.stdout, named.stdout


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ("goldens = 3", "pyproject.toml:2: [tool.canrig] goldens = 3: must be a folder path (a string)"),
        ('goldens = "nowhere"', "pyproject.toml:2: [tool.canrig] goldens = 'nowhere': no such folder"),
    ],
)
def test_a_bad_goldens_setting_is_a_usage_error_naming_file_line_and_key(tmp_path, table, message):
    (tmp_path / "pyproject.toml").write_text(f"[tool.canrig]\n{table}\n")
    out = _pytest(tmp_path, "--co")
    assert out.returncode == 4, out.stdout + out.stderr
    assert message in out.stderr


def test_without_goldens_the_plugin_collects_nothing_and_update_is_refused(tmp_path):
    (tmp_path / "pyproject.toml").write_text('[project]\nname = "x"\n')
    (tmp_path / "test_x.py").write_text("def test_x():\n    assert True\n")
    out = _pytest(tmp_path, "--co", "-q")
    assert out.returncode == 0 and "1 test collected" in out.stdout, out.stdout + out.stderr
    refused = _pytest(tmp_path, "--canrig-update")
    assert refused.returncode == 4
    assert "--canrig-update: no goldens configured (give --canrig-goldens DIR" in refused.stderr


def test_in_canrigs_own_run_the_plugin_is_loaded_and_inert(request):
    assert [e.value for e in entry_points(group="pytest11") if e.name == "canrig"] == [
        "canrig.tools.replay.pytest_plugin"
    ]
    assert request.config.pluginmanager.hasplugin("canrig")
    # canrig configures no goldens: its own golden traces are test_golden.py's, collected once
    assert request.config.stash.get(pytest_plugin._ROOT, None) is None
    assert not any(isinstance(item, pytest_plugin.GoldenItem) for item in request.session.items)


def test_a_realtime_golden_is_not_recorded_again(tmp_path, data_dir):
    folder = tmp_path / "rt"
    shutil.copytree(data_dir / "traces" / "sea-rise-fir-realtime", folder)
    before = (folder / TRACE).read_bytes()
    with pytest.raises(GoldenError, match=r"\[run\] mode = 'realtime', rig = 'process': only a lockstep run"):
        record(folder)
    assert (folder / TRACE).read_bytes() == before
