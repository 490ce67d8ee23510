"""``canrig new law``: the scaffold passes its own tests in a fresh virtual environment.

The environment is made here (``venv``, no pip) and sees only the standard library and the
packages of the environment running this test (canrig, pytest), through a ``.pth`` file that adds
that environment's site-packages as a site directory (``venv --system-site-packages`` would add
the base interpreter's, not this environment's). The scaffold is written and tested there by
subprocesses, with the project's folder as the working directory, as a user runs them.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

from canrig.tools.cli.main import main
from canrig.tools.scaffold.law import class_name


@pytest.fixture(scope="module")
def fresh_python(tmp_path_factory) -> Path:
    """The python of a new virtual environment on top of this one."""
    env_dir = tmp_path_factory.mktemp("venv") / "env"
    venv.create(env_dir, with_pip=False)
    python = env_dir / "bin" / "python"
    site = subprocess.run(
        [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    ours = sysconfig.get_paths()["purelib"]
    Path(site, "canrig-test-parent.pth").write_text(f"import site; site.addsitedir({ours!r})\n")
    return python


def _run(python: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTEST_", "PYTHON"))}
    env["COLUMNS"] = "250"  # the short test summary's lines in full
    return subprocess.run([python, *args], cwd=cwd, capture_output=True, text=True, env=env, timeout=600)


def _pytest(python: Path, project: Path, *args: str) -> subprocess.CompletedProcess:
    return _run(python, project, "-m", "pytest", "-p", "no:randomly", "-p", "no:cacheprovider", "-rA", *args)


@pytest.mark.parametrize(("name", "plant"), [("my_pd", "sea"), ("arm_pd", "arm2")])
def test_the_scaffold_passes_its_tests_in_a_fresh_environment(fresh_python, tmp_path, name, plant):
    assert _run(fresh_python, tmp_path, "-c", "import sys; print(sys.prefix)").stdout.strip() != sys.prefix
    made = _run(fresh_python, tmp_path, "-m", "canrig.tools.cli.main", "new", "law", name, "--plant", plant)
    assert made.returncode == 0, made.stdout + made.stderr
    project = tmp_path / name
    assert f"golden tests/goldens/{plant}-{name}: recorded, IDENTICAL: 2000 ticks" in made.stdout
    for rel in (f"{name}.py", "config.toml", "pyproject.toml", f"tests/test_{name}.py"):
        assert (project / rel).is_file(), rel
    assert (project / f"tests/goldens/{plant}-{name}/trace.log.gz").is_file()
    assert f'law = "./{name}.py:{class_name(name)}"' in (project / "config.toml").read_text()

    tested = _pytest(fresh_python, project, "-v")
    assert tested.returncode == 0, tested.stdout + tested.stderr
    assert "3 passed" in tested.stdout
    assert f"tests/goldens/{plant}-{name}/config.toml::{plant}-{name} PASSED" in tested.stdout
    assert "test_it_tracks_the_reference_in_a_closed_loop_run PASSED" in tested.stdout


def test_a_changed_law_fails_its_golden_saying_the_source_changed_and_update_records_it(fresh_python, tmp_path):
    made = _run(fresh_python, tmp_path, "-m", "canrig.tools.cli.main", "new", "law", "my_pd", "--plant", "sea")
    assert made.returncode == 0, made.stdout + made.stderr
    project = tmp_path / "my_pd"
    law = project / "my_pd.py"
    golden = project / "tests/goldens/sea-my_pd"

    # a comment: the same frames, another file; the golden passes and warns that the source changed
    law.write_text(law.read_text() + "# a comment\n")
    same = _pytest(fresh_python, project)
    assert same.returncode == 0 and "3 passed, 1 warning" in same.stdout, same.stdout + same.stderr
    assert "GoldenWarning" in same.stdout
    assert f"law ./my_pd.py:MyPd: its source {law.resolve()} changed since the golden was recorded" in same.stdout

    # more link damping: changes the frames once the link moves (not the law at rest)
    law.write_text(law.read_text().replace("- p.kq_nm_s_per_rad * (", "- 1.1 * p.kq_nm_s_per_rad * ("))
    failed = _pytest(fresh_python, project)
    assert failed.returncode == 1, failed.stdout + failed.stderr
    assert "FAILED tests/goldens/sea-my_pd/config.toml::sea-my_pd - sea-my_pd: DIVERGED at tick " in failed.stdout
    assert "TORQUE_COMMAND_1 differs in values (target_torque" in failed.stdout
    assert f"law ./my_pd.py:MyPd: its source {law.resolve()} changed since the golden was recorded" in failed.stdout

    updated = _pytest(fresh_python, project, "--canrig-update")
    assert "recorded again: tests/goldens/sea-my_pd/ (trace.log.gz, config.toml, metrics.json; was: DIVERGED" in (
        updated.stdout
    )
    assert updated.returncode == 0 and "3 passed" in updated.stdout, updated.stdout + updated.stderr
    assert golden.joinpath("config.toml").read_text().count(hashlib.sha256(law.read_bytes()).hexdigest()) == 1
    again = _pytest(fresh_python, project)
    assert again.returncode == 0 and "3 passed" in again.stdout, again.stdout + again.stderr


def test_an_existing_folder_is_refused_naming_it_and_left_alone(tmp_path, capsys):
    (tmp_path / "my_pd").mkdir()
    (tmp_path / "my_pd" / "mine.txt").write_text("keep")
    assert main(["new", "law", "my_pd", "--plant", "sea", "--dir", str(tmp_path / "my_pd")]) == 2
    err = capsys.readouterr().err
    assert f"canrig: error: {tmp_path / 'my_pd'}: already exists; canrig new law writes a new folder" in err
    assert [p.name for p in (tmp_path / "my_pd").iterdir()] == ["mine.txt"]


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("My-PD", "law name 'My-PD': must be a lower-case Python module name such as my_pd"),
        ("math", "law name 'math': the law's file math.py would shadow the module math"),
        ("test_pd", "law name 'test_pd': the law's file test_pd.py would shadow the module test_pd (or be taken"),
    ],
)
def test_a_bad_name_is_refused_in_one_line(tmp_path, capsys, name, message):
    assert main(["new", "law", name, "--plant", "sea", "--dir", str(tmp_path / "x")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_help_explains_what_is_written(capsys):
    with pytest.raises(SystemExit):
        main(["new", "law", "--help"])
    out = capsys.readouterr().out
    for text in ("tests/goldens/P-NAME/", "[tool.canrig] goldens", "must not exist yet", "Exit status: 0 written, 2"):
        assert text in out, text
