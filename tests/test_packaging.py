"""One import name: installing canrig adds ``canrig`` to site-packages and nothing else.

The source folders keep their places (``firmware_py/``, ``rig_sim/``, ``dbc/``, ``tools/``) and are
mapped under the ``canrig`` package by ``pyproject.toml``; the package ``canrig`` itself (the
Python API, ``import canrig; canrig.run(...)``) is the folder ``tools/api``. These tests build the real wheel, read
what it would install, and run canrig from a folder that has ``dbc/`` and ``tools/`` packages of its
own (CAN engineers keep their DBC files in exactly such a folder).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SOURCE_FOLDERS = ("dbc", "firmware_py", "rig_sim", "runtime", "tools")
#: The folder of the package ``canrig`` itself (its ``__init__`` is the Python API).
API_FOLDER = "tools/api"


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def _package_name(folder: str) -> str:
    """The name a folder installs as: ``tools/api`` -> ``canrig``, ``tools/run`` -> ``canrig.tools.run``."""
    if folder == API_FOLDER or folder.startswith(API_FOLDER + "/"):
        return "canrig" + folder[len(API_FOLDER) :].replace("/", ".")
    return "canrig." + folder.replace("/", ".")


def test_every_package_folder_is_listed():
    """The explicit package list cannot drift from the folders: every folder with an __init__.py,
    under the name it installs as (``tools/api`` as ``canrig``, not also as ``canrig.tools.api``)."""
    on_disk = sorted(
        _package_name(p.parent.relative_to(ROOT).as_posix())
        for top in SOURCE_FOLDERS
        for p in (ROOT / top).rglob("__init__.py")
    )
    listed = sorted(_pyproject()["tool"]["setuptools"]["packages"])
    assert listed == on_disk
    assert "canrig" in listed and "canrig.tools.api" not in listed


def test_each_source_folder_maps_under_canrig():
    mapping = _pyproject()["tool"]["setuptools"]["package-dir"]
    assert mapping == {"canrig": API_FOLDER, **{f"canrig.{top}": top for top in SOURCE_FOLDERS}}


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    # build from a copy: setuptools writes build/ and *.egg-info into the source tree
    src = tmp_path_factory.mktemp("src")
    for name in ("pyproject.toml", "README.md", *SOURCE_FOLDERS):
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(ROOT / name, src / name)
    argv = [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--disable-pip-version-check"]
    res = subprocess.run([*argv, "-w", str(out), str(src)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    (found,) = out.glob("canrig-*.whl")
    return found


def test_the_wheel_installs_one_top_level_name(wheel):
    with zipfile.ZipFile(wheel) as zf:
        names = zf.namelist()
        tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
        (top_level,) = [n for n in names if n.endswith(".dist-info/top_level.txt")] or [None]
        declared = zf.read(top_level).decode().split() if top_level else None
    assert tops == {"canrig"}
    if declared is not None:
        assert declared == ["canrig"]
    # the contract travels with the code
    assert "canrig/dbc/canrig.dbc" in names
    assert "canrig/rig_sim/__main__.py" in names and "canrig/firmware_py/__main__.py" in names
    # the API folder installs once, as the package canrig
    assert "canrig/__init__.py" in names
    assert not [n for n in names if n.startswith("canrig/tools/api/")]


def test_the_installed_wheel_gives_the_api(wheel, tmp_path):
    """``pip install`` of the real wheel (not editable): ``import canrig`` is the API, the
    subpackages come from the same installation, and ``canrig.run`` runs from it."""
    target = tmp_path / "site"
    argv = [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--disable-pip-version-check"]
    res = subprocess.run([*argv, "--target", str(target), str(wheel)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    code = (
        "import sys, canrig\n"
        "assert 'numpy' not in sys.modules, 'import canrig imported numpy'\n"
        "import canrig.dbc, canrig.tools.run.session\n"
        "r = canrig.run(law='rise-fir', duration_s=0.2, out=sys.argv[1])\n"
        "print(canrig.__file__, canrig.dbc.__file__, canrig.tools.run.session.__file__, sep='\\n')\n"
        "print(r.exit_code, len(r.samples['t_s']), r.metrics['ticks'])\n"
    )
    # PYTHONPATH puts the installed copy before the editable install of this checkout
    env = {**{k: v for k, v in os.environ.items() if k != "PYTHONPATH"}, "PYTHONPATH": str(target)}
    user = tmp_path / "elsewhere"
    user.mkdir()
    res = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "run")],
        cwd=user,
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    *files, last = res.stdout.split("\n")[:-1]
    assert all(Path(f).resolve().is_relative_to(target.resolve()) for f in files), files
    assert last == "0 200 200"


def test_entry_point_names_the_namespace(wheel):
    with zipfile.ZipFile(wheel) as zf:
        (ep,) = [n for n in zf.namelist() if n.endswith(".dist-info/entry_points.txt")]
        text = zf.read(ep).decode()
    assert "canrig = canrig.tools.cli.main:main" in text


def _impostor_folder(tmp_path: Path) -> Path:
    """A user's project folder with ``dbc/`` and ``tools/`` packages that would break canrig."""
    user = tmp_path / "user-project"
    for name in ("dbc", "tools", "firmware_py", "rig_sim"):
        (user / name).mkdir(parents=True)
        (user / name / "__init__.py").write_text(f"raise ImportError('the user\\'s own {name} package')\n")
    (user / "dbc" / "my_vehicle.dbc").write_text('VERSION ""\n')
    return user


def test_realtime_run_with_rig_process_from_a_folder_with_its_own_packages(tmp_path):
    """The rig child starts as ``python -m canrig.rig_sim`` and never imports the user's ``dbc``."""
    user = _impostor_folder(tmp_path)
    out = tmp_path / "run"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    canrig = Path(sys.executable).with_name("canrig")
    res = subprocess.run(
        [
            str(canrig),
            "run",
            "--mode",
            "realtime",
            "--rig",
            "process",
            "--rate",
            "100",
            "--duration",
            "0.5",
            "--out",
            str(out),
            "--quiet",
        ],
        cwd=user,
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert res.returncode == 0, res.stdout + res.stderr + (out / "rig.log").read_text(errors="replace")
    metrics = json.loads((out / "metrics.json").read_text())
    # what is under test is where the modules come from, not timing: a deadline missed on a loaded
    # machine holds a tick (not counted in "ticks") without failing the run
    assert metrics["completed"] is True and metrics["ticks_planned"] == 50 and metrics["ticks"] > 0
    assert metrics["rig_mode"] == "process" and metrics["mode"] == "realtime"


@pytest.mark.parametrize("module", ["canrig.rig_sim", "canrig.firmware_py", "canrig.tools.cli.main"])
def test_modules_start_from_a_folder_with_its_own_packages(tmp_path, module):
    user = _impostor_folder(tmp_path)
    res = subprocess.run([sys.executable, "-m", module, "--help"], cwd=user, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert "usage:" in res.stdout


def test_an_installed_wheel_runs_from_a_folder_outside_the_clone(wheel, tmp_path):
    """``pip install .`` (not editable) into a fresh virtual environment, then ``canrig --help``,
    ``canrig run``, ``canrig replay`` of a golden trace, ``canrig faultmatrix`` (one case) and
    ``canrig bench --quick`` from a folder outside the clone, with packages named like canrig's
    own in it.

    The environment is made offline and fast: its dependencies are this one's (a ``.pth`` file
    naming this environment's site-packages, which does not process the editable install's own
    ``.pth``), and pip installs the wheel built from a copy of the sources (what ``pip install .``
    builds) with ``--no-deps``. Every module must then come from the new environment.
    """
    import site
    import sysconfig

    venv = tmp_path / "venv"
    # without a pip of its own (ensurepip costs seconds): this environment's pip installs into it
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=300)
    vpy = venv / "bin" / "python"
    purelib = subprocess.run(
        [str(vpy), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    ours = [p for p in {sysconfig.get_paths()["purelib"], *site.getsitepackages()} if Path(p).is_dir()]
    (Path(purelib) / "dependencies-of-the-test-env.pth").write_text("".join(f"{p}\n" for p in ours))
    pip = [sys.executable, "-m", "pip", "--python", str(vpy), "install", "--quiet", "--no-deps", "--no-index"]
    pip.append("--disable-pip-version-check")
    res = subprocess.run([*pip, str(wheel)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr

    user = _impostor_folder(tmp_path)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    canrig = str(venv / "bin" / "canrig")

    def call(*argv: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
        return subprocess.run(argv, cwd=user, capture_output=True, text=True, timeout=timeout, env=env)

    where = call(str(vpy), "-c", "import canrig.tools.cli.main as m, canrig.dbc as d; print(m.__file__, d.__file__)")
    assert where.returncode == 0, where.stderr
    assert all(f.startswith(purelib) for f in where.stdout.split()), where.stdout

    helped = call(canrig, "--help")
    assert helped.returncode == 0 and "faultmatrix" in helped.stdout and "stallprobe" in helped.stdout

    ran = call(canrig, "run", "--duration", "0.5", "--out", str(tmp_path / "run"), "--quiet")
    assert ran.returncode == 0, ran.stderr
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["completed"] is True

    golden = tmp_path / "golden"
    shutil.copytree(ROOT / "tests" / "data" / "traces" / "sea-rise-fir", golden)
    replayed = call(canrig, "replay", str(golden / "trace.log.gz"))
    assert replayed.returncode == 0, replayed.stdout + replayed.stderr
    assert "IDENTICAL:" in replayed.stdout

    matrix = call(canrig, "faultmatrix", "--fault", "corrupt=0.01@ENCODERS_1", "--duration", "0.5")
    assert matrix.returncode == 0, matrix.stdout + matrix.stderr
    assert "| `corrupt=0.01@ENCODERS_1` | tolerated | tolerated" in matrix.stdout

    benched = call(canrig, "bench", "--quick", "--json", str(tmp_path / "bench.json"), timeout=900)
    assert benched.returncode == 0, benched.stdout[-2000:] + benched.stderr[-2000:]
    assert json.loads((tmp_path / "bench.json").read_text())["lockstep_ticks_per_s"]
