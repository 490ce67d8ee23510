"""A package installed with pip in a fresh virtual environment registers a law, a reference and a
plant by entry point, and ``canrig run --law NAME --reference NAME`` and ``canrig run --plant NAME
--law NAME`` run them (the issue's "Done when").

The package (tests/data/plugin_package/) is built and installed by pip itself, offline: its build
backend is in-tree, and the fresh environment sees this checkout's canrig (and its dependencies)
through a ``.pth`` file, as a ``--system-site-packages`` environment sees the system's packages."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import venv
from pathlib import Path

PACKAGE = Path(__file__).parent / "data" / "plugin_package"
EXAMPLES = Path(__file__).parent.parent / "examples"


def test_pip_installed_package_registers_a_law_a_reference_and_a_plant(tmp_path):
    env = tmp_path / "venv"
    venv.EnvBuilder(with_pip=False).create(env)
    python = env / "bin" / "python"
    site = subprocess.run(
        [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True, text=True, check=True,
    ).stdout.strip()  # fmt: skip
    parent = sysconfig.get_paths()["purelib"]  # this environment's: canrig and its dependencies
    Path(site, "canrig_parent_env.pth").write_text(f"import site; site.addsitedir({parent!r})\n")
    src = tmp_path / "pkg"
    shutil.copytree(PACKAGE, src, ignore=shutil.ignore_patterns("__pycache__", "build", "*.egg-info"))
    # its plant is canrig's own example, as a user would package it
    shutil.copyfile(EXAMPLES / "pendulum.py", src / "canrig_demo_plugins" / "plants.py")
    pip = subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "--no-build-isolation",
         "--no-index", "--quiet", str(src)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert pip.returncode == 0, pip.stdout + pip.stderr
    out = tmp_path / "run"
    res = subprocess.run(
        [python, "-m", "canrig.tools.cli.main", "run", "--no-plot", "--law", "demo-pd", "--reference", "demo-ramp",
         "--duration", "1.0", "--quiet", "--out", str(out)],
        capture_output=True, text=True, timeout=300, cwd=tmp_path,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["completed"] and m["law"] == "demo-pd" and m["ticks"] == 1000
    doc = tomllib.loads((out / "config.toml").read_text())
    assert doc["run"]["reference"] == "demo-ramp"
    source = Path(doc["run"]["law_source"])
    assert source.name == "laws.py" and source.parent.name == "canrig_demo_plugins"
    assert str(source).startswith(str(env)) and len(doc["run"]["law_source_sha256"]) == 64
    # its plant with its law: the geared pendulum (motor encoder only) on the SEA's application
    cfg = tmp_path / "pendulum.toml"
    cfg.write_text(
        '[run]\nplanner = "none"\n\n[controller.sea]\nmotor_counts_per_rev = 100000\ngravity_nm = 0.0\n'
        "target_rad = 0.5\n\n[controller.law]\nkp = 8.0\nkd = 1.0\ngravity_nm = 2.0\n"
    )
    out = tmp_path / "pendulum"
    res = subprocess.run(
        [python, "-m", "canrig.tools.cli.main", "run", "--no-plot", "--plant", "demo-pendulum", "--law", "demo-pd",
         "--config", str(cfg), "--duration", "2.0", "--quiet", "--out", str(out)],
        capture_output=True, text=True, timeout=300, cwd=tmp_path,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    doc = tomllib.loads((out / "config.toml").read_text())
    assert doc["run"]["plant"] == "demo-pendulum" and doc["run"]["application"] == "sea"
    assert "gear_ratio" in doc["rig"]["demo-pendulum"]  # [rig.<name>] for a plant registered by name
    with open(out / "samples.csv", encoding="utf-8") as fh:
        last = dict(zip(next(csv.reader(fh)), list(csv.reader(fh))[-1]))
    assert abs(float(last["theta_rad"]) - 0.5) < 0.01  # the motor encoder's angle brought to the target
    # the base environment does not see the package: the name is the installed package's alone
    other = subprocess.run(
        [sys.executable, "-m", "canrig.tools.cli.main", "run", "--law", "demo-pd", "--duration", "0.1"],
        capture_output=True, text=True, timeout=120, cwd=tmp_path,
    )  # fmt: skip
    assert other.returncode == 2 and "law 'demo-pd': no such name" in other.stderr
