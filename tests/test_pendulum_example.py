"""The pendulum example end to end: a plug-in plant (examples/pendulum.py) run by a plug-in law and
reference (examples/pendulum_pd.py) on the application of its feedback kind, in lockstep through
``canrig run``; its trace replays IDENTICAL; and the controller alone (``python -m
canrig.firmware_py``) runs it against a standalone rig process without importing the plant or
anything of ``rig_sim``."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hil import Bench

from canrig.runtime.configfile import ConfigError
from canrig.tools.run.config import resolve, write_config

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "examples" / "pendulum.toml"
PENDULUM = "examples/pendulum.py:Pendulum"
LAW = "examples/pendulum_pd.py:PendulumPD"
PY = sys.executable
TARGET_RAD = math.pi / 3

# The loop, from examples/pendulum.toml: J = 0.05 + 50^2 * 2e-5 = 0.1 kg m^2, b = 0.1 Nm s/rad,
# kp = 10 Nm/rad, kd = 1.9 Nm s/rad. With the law's gravity term equal to the plant's, the error
# e = q_d - q obeys  J e'' + (kd + b) e' + kp e = J q_d'' + b q_d', critically damped at 10 rad/s
# (kd + b = 2 sqrt(kp J)). A critically damped loop's impulse response is never negative and its
# DC gain is 1 / kp, so  |e(t)| <= max |J q_d'' + b q_d'| / kp  at every instant.
J, B, KP = 0.1, 0.1, 10.0


def _swing_up_forcing_bound_rad() -> float:
    """max |J q_d'' + b q_d'| / kp over the quintic swing-up to 60 degrees in 1 s (rad)."""
    u = np.linspace(0.0, 1.0, 100_001)
    qd_dot = TARGET_RAD * 30.0 * u**2 * (1.0 - u) ** 2
    qd_ddot = TARGET_RAD * 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u)
    return float(np.abs(J * qd_ddot + B * qd_dot).max() / KP)


def _run(tmp_path: Path, *flags: str) -> Path:
    out = tmp_path / "run"
    done = subprocess.run(
        [
            PY,
            "-m",
            "canrig.tools.cli.main",
            "run",
            "--no-plot",
            "--plant",
            PENDULUM,
            "--law",
            LAW,
            "--config",
            str(CONFIG),
            "--duration",
            "3",
            "--out",
            str(out),
            *flags,
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return out


@pytest.fixture(scope="module")
def lockstep_run(tmp_path_factory) -> Path:
    return _run(tmp_path_factory.mktemp("pendulum"))


def test_the_lockstep_run_swings_up_and_settles_at_60_degrees(lockstep_run):
    metrics = json.loads((lockstep_run / "metrics.json").read_text())
    assert metrics["completed"] and metrics["faults"] == [] and metrics["ticks"] == 3000
    (joint,) = metrics["joints"]
    assert joint["target_rad"] == pytest.approx(TARGET_RAD) and joint["motion_end_s"] == 1.0
    samples = np.genfromtxt(lockstep_run / "samples.csv", delimiter=",", names=True)
    # The pendulum has the motor encoder only: the law's link angle is the motor's.
    assert np.array_equal(samples["q_rad"], samples["theta_rad"])
    e = samples["q_target_rad"] - samples["q_rad"]
    # Tracking: the critically damped bound above (4.0 degrees), plus one encoder count (2 pi / 100000
    # rad) and one torque step on the bus (0.01 Nm / kp) for the quantisation the bound ignores.
    bound = _swing_up_forcing_bound_rad() + 2 * math.pi / 100_000 + 0.01 / KP
    assert np.abs(e).max() <= bound
    # At rest the law's PD term is what the bus's rounding leaves, |kp e| <= 0.005 Nm (half of the
    # 0.01 Nm torque step), so from 2 s (1 s after the swing-up ends, ten time constants) the
    # measured angle is within 0.005 / kp rad of the target, plus one encoder count.
    late = samples["t_s"] >= 2.0
    assert np.abs(e[late]).max() <= 0.005 / KP + 2 * math.pi / 100_000
    assert joint["max_error_after_2s_rad"] <= 0.005 / KP + 2 * math.pi / 100_000
    # The 0.5-degree band is entered for good within half a second of the end of the swing-up
    # (the free response of the 10 rad/s loop from an error under the 4-degree bound).
    assert joint["settling_time_s"] is not None and joint["settling_time_s"] <= 1.5
    assert not joint["limit_hit"] and joint["peak_torque_nm"] < 10.0


def test_the_lockstep_trace_replays_identical(lockstep_run):
    done = subprocess.run(
        [PY, "-m", "canrig.tools.cli.main", "replay", str(lockstep_run / "trace.log")],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert "IDENTICAL: 3000 ticks" in done.stdout


def test_with_the_rig_as_a_process_the_lockstep_trace_is_the_same(lockstep_run, tmp_path):
    """``--rig process``: the pendulum in a ``canrig rig`` child on a bus server, frame for frame
    the in-process run (the trace digest covers every frame both ways)."""
    process_run = _run(tmp_path, "--rig", "process")
    digest = json.loads((process_run / "metrics.json").read_text())["trace_digest"]
    assert digest == json.loads((lockstep_run / "metrics.json").read_text())["trace_digest"]
    assert json.loads((process_run / "metrics.json").read_text())["rig_mode"] == "process"


def test_the_effective_configuration_carries_what_the_controller_needs_of_the_plant(monkeypatch):
    monkeypatch.chdir(ROOT)
    doc = resolve(CONFIG).doc
    assert doc["run"]["application"] == "sea"  # FEEDBACK_LAYOUTS["encoders"]
    sea = doc["controller"]["sea"]
    assert sea["motor_counts_per_rev"] == 4 * 500 * 50 and sea["link_encoder"] is False


@pytest.mark.parametrize(
    ("override", "message"),
    [
        (
            {"application": "arm2"},
            "run.application = 'arm2': plant examples/pendulum.py:Pendulum reports feedback role 'encoders', "
            "whose application is 'sea'",
        ),
        ({"plant": "examples/no_such.py:Pendulum"}, "run.plant: plant 'examples/no_such.py:Pendulum': no file"),
    ],
)
def test_a_plug_in_plant_the_controller_cannot_run_is_one_line(monkeypatch, override, message):
    monkeypatch.chdir(ROOT)
    with pytest.raises(ConfigError) as exc:
        resolve(CONFIG, override)
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_a_configured_encoder_scaling_that_is_not_the_plant_s_is_named(tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)
    cfg = tmp_path / "bad.toml"
    limit = "torque_limit_nm = 10.0"
    cfg.write_text(CONFIG.read_text().replace(limit, f"{limit}\nmotor_counts_per_rev = 400000"))
    with pytest.raises(ConfigError) as exc:
        resolve(cfg)
    text = str(exc.value)
    assert "controller.sea.motor_counts_per_rev = 400000: plant examples/pendulum.py:Pendulum reports 100000" in text
    line = cfg.read_text().splitlines().index("motor_counts_per_rev = 400000") + 1
    assert text.startswith(f"{cfg}:{line}: ")  # file and line of the key


def test_the_controller_process_runs_the_pendulum_without_importing_it(tmp_path, monkeypatch, lockstep_run):
    """A standalone rig process serves the pendulum on a bus server; the controller is ``python -m
    canrig.firmware_py`` with the effective configuration ``canrig run`` writes (its own process,
    tests/controller_modules.py around it reads ``sys.modules`` when it has finished)."""
    monkeypatch.chdir(ROOT)
    config = tmp_path / "config.toml"
    write_config(resolve(CONFIG, {"duration_s": 3.0}).doc, config)
    bench = Bench(tmp_path)
    try:
        bench.rig("--plant", PENDULUM, "--config", str(config))
        ctrl = subprocess.run(
            [
                PY,
                str(ROOT / "tests" / "controller_modules.py"),
                "--config",
                str(config),
                "--out",
                str(tmp_path / "c"),
                *bench.bus_args(),
            ],
            capture_output=True,
            text=True,
            timeout=300,
            cwd=ROOT,
        )
    finally:
        bench.close()
    assert ctrl.returncode == 0, ctrl.stdout[-2000:] + ctrl.stderr[-2000:]
    assert "ticks 3000, faults 0" in ctrl.stdout
    modules = json.loads(ctrl.stdout.rsplit("MODULES ", 1)[1])
    assert "canrig.firmware_py.apps.sea" in modules  # the application of the pendulum's feedback kind
    assert [m for m in modules if m.startswith("canrig_plugin_") and "pendulum_pd" in m]  # the law, loaded
    assert [m for m in modules if "rig_sim" in m or m.startswith("canrig.tools")] == []
    assert [m for m in modules if re.fullmatch(r"canrig_plugin_pendulum_[0-9a-f]{12}|pendulum", m)] == []  # no plant
    # The same loop on the same plant: the controller alone records the samples canrig run did.
    alone = (tmp_path / "c" / "samples.csv").read_text().splitlines()
    ours = (lockstep_run / "samples.csv").read_text().splitlines()
    assert alone == ours


_ARM_LIKE = """
from canrig.rig_sim.encoders import AbsoluteEncoder

class TwoJoints:
    Params = None
    node_ids = (1, 2)
    feedback_role = "joint_position"
    max_step_s = 1e-3

    def __init__(self, params):
        self.encoders = ((AbsoluteEncoder({counts}),), (AbsoluteEncoder({other}),))
        self.peak_torque_nm = (10.0, 10.0)

    def initial_state(self):
        return [0.0, 0.0, 0.0, 0.0]

    def derivatives(self, t, x, torques):
        return [x[2], x[3], torques[0], torques[1]]

    def sensor_angles(self, x):
        return ((x[0],), (x[1],))
"""


def test_a_plug_in_with_the_arm_s_feedback_gets_the_arm_s_application_and_its_joint_counts(tmp_path):
    (tmp_path / "two.py").write_text(_ARM_LIKE.format(counts=65536, other=65536), encoding="utf-8")
    doc = resolve(None, {"plant": f"{tmp_path / 'two.py'}:TwoJoints", "law": "tanh"}).doc
    assert doc["run"]["application"] == "arm2" and doc["controller"]["arm2"]["counts_per_rev"] == 65536
    (tmp_path / "mixed.py").write_text(_ARM_LIKE.format(counts=65536, other=131072), encoding="utf-8")
    with pytest.raises(ConfigError, match=r"its joints' encoders count \[65536, 131072\] per turn"):
        resolve(None, {"plant": f"{tmp_path / 'mixed.py'}:TwoJoints", "law": "tanh"})
