"""The files ``canrig new law`` writes, as :class:`string.Template` texts (``$name`` is filled in).

Placeholders: ``$module`` (the law's file without ``.py``, the NAME given), ``$cls`` (its class),
``$project`` (the distribution name), ``$plant``, ``$golden`` (the golden's folder name) and, in
``config.toml``, ``$law_table`` (the ``[controller.law]`` table with the defaults of the law's Params). Gains
are the ones :mod:`canrig.tools.scaffold.law` tuned so that the law's own test passes: the SEA's
link settles inside 0.5 deg of the target by 1.4 s with the FIR-DF planner; the arm's joints track
paper B's reference inside 0.5 deg from 1.1 s, neither hitting its drive's torque limit.
"""

from __future__ import annotations

__all__ = ["ARM2_LAW", "CONFIG", "GITIGNORE", "LAWS", "PYPROJECT", "README", "SEA_LAW", "TEST"]

SEA_LAW = '''\
"""$cls: a PD law for canrig's series elastic actuator (SEA), written by ``canrig new law``.

    tau = kp (theta_d - theta) + kd (theta_d' - theta') - kq (q' - q_d') + G sin(q_d)

PD on the motor towards the planner's motor reference theta_d (``[run] planner``: paper A's FIR-DF
shaped trajectory by default), damping of the link's vibration through the spring (kq, on the link
velocity), and static gravity compensation G sin(q_d) at the link's reference q_d. canrig clamps
the demand to the drive's limit and stops safely if it raises or returns NaN.

Run it from this folder: ``canrig run --config config.toml`` (its ``[run] law`` names this file and
class, ``[controller.law]`` holds the gains below), or ``canrig run --law ./$module.py:$cls``.
The protocol it follows: ``canrig.firmware_py.laws.protocol``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from canrig.firmware_py.laws.protocol import SeaInput
from canrig.runtime.configfile import require


@dataclass(frozen=True)
class ${cls}Params:
    """Table ``[controller.law]`` of config.toml."""

    #: Gain on the motor's position error theta_d - theta (Nm/rad).
    kp_nm_per_rad: float = 60.0
    #: Gain on the motor's velocity error theta_d' - theta' (Nm s/rad).
    kd_nm_s_per_rad: float = 3.0
    #: Damping of the link through the spring: gain on q' - q_d' (Nm s/rad).
    kq_nm_s_per_rad: float = 3.0
    #: G = m g l of the link, for the gravity compensation G sin(q_d) (Nm).
    gravity_nm: float = 6.7

    def __post_init__(self) -> None:
        require(self.kp_nm_per_rad > 0, "kp_nm_per_rad", self.kp_nm_per_rad, "must be > 0")
        require(self.kd_nm_s_per_rad >= 0, "kd_nm_s_per_rad", self.kd_nm_s_per_rad, "must be >= 0")
        require(self.kq_nm_s_per_rad >= 0, "kq_nm_s_per_rad", self.kq_nm_s_per_rad, "must be >= 0")


class $cls:
    """PD on the motor with link damping and gravity compensation (module docstring)."""

    Params = ${cls}Params
    plants = ("sea",)

    def __init__(self, params: ${cls}Params, period_s: float) -> None:
        self.params = params
        self.period_s = period_s

    def reset(self) -> None:
        """Nothing to reset: the law keeps no state between ticks."""

    def update(self, x: SeaInput) -> float:
        """The motor torque demand for this tick (Nm)."""
        p = self.params
        return (
            p.kp_nm_per_rad * (x.theta_d_rad - x.theta_rad)
            + p.kd_nm_s_per_rad * (x.theta_d_dot_rad_s - x.theta_dot_rad_s)
            - p.kq_nm_s_per_rad * (x.q_dot_rad_s - x.q_d_dot_rad_s)
            + p.gravity_nm * math.sin(x.q_d_rad)
        )
'''

ARM2_LAW = '''\
"""$cls: a PD law for canrig's two-link arm, written by ``canrig new law``.

    tau = Kp (qd - q) + Kd (qd' - q') + G(q) + M(q) qd''

PD on each joint's tracking error, plus the arm's gravity G(q) and the inertia its reference
accelerates, M(q) qd'', from the model below (paper B's two-link arm: M(q) = [[a + 2 b cos q2,
c + b cos q2], [c + b cos q2, c]], G(q) = (g1 sin q1 + g2 sin(q1 + q2), g2 sin(q1 + q2))). canrig
clamps each demand to its drive's limit and stops safely if it raises or returns NaN.

Run it from this folder: ``canrig run --config config.toml`` (its ``[run] law`` names this file and
class, ``[controller.law]`` holds the gains below), or ``canrig run --plant arm2 --law
./$module.py:$cls``. The protocol it follows: ``canrig.firmware_py.laws.protocol``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from canrig.firmware_py.laws.protocol import ArmInput
from canrig.runtime.configfile import require


@dataclass(frozen=True)
class ${cls}Params:
    """Table ``[controller.law]`` of config.toml: one entry per joint where a tuple."""

    #: Gains on the position errors qd - q (Nm/rad).
    kp_nm_per_rad: tuple[float, ...] = (1000.0, 80.0)
    #: Gains on the velocity errors qd' - q' (Nm s/rad).
    kd_nm_s_per_rad: tuple[float, ...] = (100.0, 8.0)
    #: g1, g2 of the gravity G(q) (Nm).
    gravity_nm: tuple[float, ...] = (48.02, 1.96)
    #: a, b, c of the mass matrix M(q) (kg m^2).
    inertia_kg_m2: tuple[float, ...] = (3.3, 0.12, 0.11)

    def __post_init__(self) -> None:
        for key in ("kp_nm_per_rad", "kd_nm_s_per_rad", "gravity_nm"):
            require(len(getattr(self, key)) == 2, key, list(getattr(self, key)), "must have one entry per joint (2)")
        require(len(self.inertia_kg_m2) == 3, "inertia_kg_m2", list(self.inertia_kg_m2), "must be [a, b, c]")
        require(min(self.kp_nm_per_rad) > 0, "kp_nm_per_rad", list(self.kp_nm_per_rad), "must be > 0")
        require(min(self.kd_nm_s_per_rad) >= 0, "kd_nm_s_per_rad", list(self.kd_nm_s_per_rad), "must be >= 0")


class $cls:
    """PD per joint with gravity compensation and inertia feed-forward (module docstring)."""

    Params = ${cls}Params
    plants = ("arm2",)

    def __init__(self, params: ${cls}Params, period_s: float) -> None:
        self.params = params
        self.period_s = period_s

    def reset(self) -> None:
        """Nothing to reset: the law keeps no state between ticks."""

    def update(self, x: ArmInput) -> Sequence[float]:
        """The torque demand of each joint for this tick (Nm)."""
        p = self.params
        q1, q2 = x.q_rad
        a, b, c = p.inertia_kg_m2
        g1, g2 = p.gravity_nm
        m11, m12, m22 = a + 2.0 * b * math.cos(q2), c + b * math.cos(q2), c
        a1, a2 = x.qd_ddot_rad_s2
        g12 = g2 * math.sin(q1 + q2)
        feedforward = (m11 * a1 + m12 * a2 + g1 * math.sin(q1) + g12, m12 * a1 + m22 * a2 + g12)
        return [
            p.kp_nm_per_rad[i] * (x.qd_rad[i] - x.q_rad[i])
            + p.kd_nm_s_per_rad[i] * (x.qd_dot_rad_s[i] - x.q_dot_rad_s[i])
            + feedforward[i]
            for i in range(2)
        ]
'''

#: The law's file by plant.
LAWS = {"sea": SEA_LAW, "arm2": ARM2_LAW}

CONFIG = """\
# The configuration of $cls's runs: `canrig run --config config.toml` from this folder (the law's
# file is read from the working directory). `canrig run` writes the complete effective configuration
# into each run folder; the keys not given here take canrig's defaults (docs: configuration).
[run]
plant = "$plant"
law = "./$module.py:$cls"
duration_s = 3.0

# ${cls}Params in $module.py: the gains
$law_table
"""

PYPROJECT = """\
[project]
name = "$project"
version = "0.1.0"
description = "$cls: a control law for canrig's $plant"
requires-python = ">=3.11"
dependencies = ["canrig"]

# Once this project is installed (pip install -e .), `canrig run --law $module` finds the law by
# name if you register it:
# [project.entry-points."canrig.laws"]
# $module = "$module:$cls"

# canrig's pytest plugin: every run folder under this folder is a golden replay test
# (`pytest --canrig-update` records them again after an intended change)
[tool.canrig]
goldens = "tests/goldens"

[tool.pytest.ini_options]
testpaths = ["tests"]
pythonpath = ["."]
"""

TEST = '''\
"""Tests of $cls: the law on its own, and a closed-loop run on canrig's rig in lockstep.

tests/goldens/$golden/ is a golden run folder (its config.toml, trace and metrics.json), which
canrig's pytest plugin replays as one more test: it fails, naming the tick and the frame, when the
law no longer sends exactly the frames it recorded. After an intended change of the law or its
gains, record it again with `pytest --canrig-update`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from $module import $cls

from canrig.firmware_py.laws.protocol import $input_cls
from canrig.tools.cli.main import main as canrig

PROJECT = Path(__file__).resolve().parent.parent
#: How close each joint stays to its reference once it has settled (canrig's settling band, rad).
BAND_RAD = math.radians(0.5)


def test_at_rest_on_the_reference_it_asks_for_the_feedforward_only():
    law = $cls($cls.Params(), period_s=0.001)
$rest_check


def test_it_tracks_the_reference_in_a_closed_loop_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(PROJECT)  # config.toml names the law by its file, from this folder
    status = canrig(["run", "--config", "config.toml", "--duration", "3", "--out", str(tmp_path / "run")])
    assert status == 0, capsys.readouterr()
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["completed"] and metrics["faults"] == []
    for joint in metrics["joints"]:
        assert joint["settling_time_s"] is not None, joint  # inside the band from then on
        assert joint["settling_time_s"] < 2.0, joint
        assert joint["max_error_after_2s_rad"] < BAND_RAD, joint
        assert not joint["limit_hit"], joint
'''

#: The rest check of :data:`TEST` by plant (indented into its test).
REST_CHECKS = {
    "sea": """\
    x = SeaInput(
        t_s=0.0, theta_rad=0.9, theta_dot_rad_s=0.0, q_rad=0.6, q_dot_rad_s=0.0,
        theta_d_rad=0.9, theta_d_dot_rad_s=0.0, q_d_rad=0.6, q_d_dot_rad_s=0.0,
    )
    assert law.update(x) == pytest.approx(law.params.gravity_nm * math.sin(0.6))""",
    "arm2": """\
    q = (0.3, -0.2)
    x = ArmInput(
        t_s=0.0, q_rad=q, q_dot_rad_s=(0.0, 0.0), qd_rad=q, qd_dot_rad_s=(0.0, 0.0), qd_ddot_rad_s2=(0.0, 0.0)
    )
    g1, g2 = law.params.gravity_nm
    assert law.update(x) == pytest.approx([g1 * math.sin(0.3) + g2 * math.sin(0.1), g2 * math.sin(0.1)])""",
}

#: The input type of a law by plant.
INPUTS = {"sea": "SeaInput", "arm2": "ArmInput"}

README = """\
# $cls

A control law for canrig's $plant, written by `canrig new law $module --plant $plant`.

- `$module.py`: the law (`$cls`, its gains in `${cls}Params`);
- `config.toml`: its runs (`[run] law = "./$module.py:$cls"`, the gains in `[controller.law]`);
- `tests/test_$module.py`: the law on its own, and a 3 s closed-loop run that must settle;
- `tests/goldens/$golden/`: a golden run folder, replayed by canrig's pytest plugin.

```sh
pytest                                   # the tests and the golden replay
canrig run --config config.toml          # one run: metrics, trace, plot in runs/...
pytest --canrig-update                   # after an intended change: record the golden again
```
"""

GITIGNORE = """\
runs/
__pycache__/
.pytest_cache/
"""
