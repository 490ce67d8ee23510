"""Plant plug-ins on the rig: the protocol and its checks, the ``[rig.plant]`` table, and the example
geared pendulum served through the virtual drives in-process (lockstep) and as a ``canrig rig``
process, its encoder frames following the pendulum's equation under a commanded torque, while the
controller process loads no plant."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import plant_master
import pytest
from hil import Bench
from scipy.integrate import solve_ivp

from canrig.rig_sim.config import RigParams, RigSetup, rig_setup_from_doc
from canrig.rig_sim.node import RigNode
from canrig.rig_sim.plants import make_plant, plant_class
from canrig.runtime.configfile import ConfigError, read_toml
from canrig.runtime.errors import PluginError

ROOT = Path(__file__).resolve().parent.parent
PENDULUM = f"{ROOT / 'examples' / 'pendulum.py'}:Pendulum"
TICKS = 400
TORQUE_NM = 1.0  # 100 steps of 0.01 Nm: exact on the bus


def _reference_counts(params, ticks: int, torque_nm: float, period_s: float = 1e-3) -> list[int]:
    """The pendulum's equation solved independently (scipy, tight tolerances), sampled at every SYNC
    and quantised as the motor encoder does. The drive applies the torque answering SYNC k over
    [t(k+1), t(k+2)]: the first command (after SYNC 0) acts from t = 1 period."""
    j = params.link_inertia_kg_m2 + params.gear_ratio**2 * params.motor_inertia_kg_m2
    b, g = params.viscous_friction_nm_s_per_rad, params.gravity_nm

    def f(t, x):
        return [x[1], (torque_nm - b * x[1] - g * math.sin(x[0])) / j]

    times = np.arange(1, ticks) * period_s
    sol = solve_ivp(f, (period_s, times[-1]), [0.0, 0.0], t_eval=times, rtol=1e-12, atol=1e-14, method="DOP853")
    cpr = round(4 * params.encoder_lines * params.gear_ratio)
    return [0] + [math.floor(q * cpr / (2 * math.pi)) for q in sol.y[0]]


def _in_process(spec: str, doc_rig: dict | None = None) -> tuple[RigNode, list[list[int]]]:
    rig = RigNode(rig_setup_from_doc({"run": {"plant": spec}, "rig": doc_rig or {}}))
    inbox = list(rig.boot())

    def send(msg):
        inbox.extend(rig.handle(msg))

    def recv(timeout):
        return inbox.pop(0) if inbox else None

    return rig, plant_master.run(send, recv, "encoders", (1,), TICKS, TORQUE_NM)


def test_the_pendulum_in_process_follows_its_equation_under_a_commanded_torque():
    rig, counts = _in_process(PENDULUM)
    motor = [c[0] for c in counts]
    want = _reference_counts(rig.plant.params, TICKS, TORQUE_NM)
    assert max(abs(a - b) for a, b in zip(motor, want)) <= 1  # a count at most, at a quantisation edge
    assert motor[-1] > 5000  # it swung up: about 0.54 rad after 0.4 s at 1 Nm
    assert {c[1] for c in counts} == {0}  # no load encoder: ENCODERS_1.load_position reports 0
    assert rig.faults == [] and rig.late_commands == 0 and rig.missing_commands == 0
    assert rig.metrics()["plant"] == PENDULUM and rig.substeps == 1  # max_step_s = 1 ms at 1 kHz


def test_the_pendulum_s_drive_keeps_its_watchdogs_and_clamp():
    from canrig.dbc.e2e import sync_counter
    from canrig.firmware_py.encode import CommandFrames
    from canrig.runtime.faults import FaultReason

    rig, _ = _in_process(PENDULUM)
    tx = CommandFrames((1,))
    rig.handle(tx.torque(1, 50.0, sync_counter(TICKS - 1)))  # five times the pendulum's peak torque
    rig.handle(tx.sync(sync_counter(TICKS)))
    assert rig.drives[1].torque_nm == 10.0 and rig.drives[1].saturations == 1  # clamped to peak_torque_nm
    emcy = []
    for k in range(TICKS + 1, TICKS + 5):  # then no command: the command timeout (3 SYNCs) faults the drive
        emcy += [k for m in rig.handle(tx.sync(sync_counter(k))) if m.arbitration_id == 0x81]  # EMCY_1
    assert [f.reason for f in rig.faults] == [FaultReason.COMMAND_TIMEOUT] and rig.drives[1].torque_nm == 0.0
    assert emcy == [TICKS + 3] and rig.faults[0].periods_to_zero_torque == 3


def test_the_pendulum_s_parameters_come_from_rig_plant():
    rig, counts = _in_process(PENDULUM, {"plant": {"gear_ratio": 100.0, "gravity_nm": 0.0}})
    assert rig.plant.params.gear_ratio == 100.0 and rig.plant.encoders[0][0].counts_per_rev == 200_000
    want = _reference_counts(rig.plant.params, TICKS, TORQUE_NM)
    assert max(abs(c[0] - w) for c, w in zip(counts, want)) <= 1


def test_the_pendulum_as_a_rig_process_serves_the_same_frames_to_a_controller_process_with_no_plant(tmp_path):
    _, in_process = _in_process(PENDULUM)
    bench = Bench(tmp_path)
    try:
        bench.rig("--plant", PENDULUM, "--out", str(tmp_path / "rig"))
        master = subprocess.run(
            [sys.executable, str(ROOT / "tests" / "plant_master.py"), bench.url, "encoders", "1", str(TICKS), "1.0"],
            capture_output=True,
            text=True,
            timeout=300,
            cwd=ROOT,
            env={"PYTHONPATH": str(ROOT.parent), "PATH": "/usr/bin:/bin"},
        )
    finally:
        bench.close()
    assert master.returncode == 0, master.stderr[-2000:]
    got = json.loads(master.stdout)
    assert got["counts"] == in_process  # lockstep over the bus: the in-process rig's frames, bit for bit
    assert got["plant_modules"] == []  # the controller process imported no plant and nothing of rig_sim
    metrics = json.loads((tmp_path / "rig" / "rig-metrics.json").read_text())
    assert metrics["plant"] == PENDULUM and metrics["faults"] == []


def _plant_file(tmp_path: Path, body: str) -> str:
    (tmp_path / "myplant.py").write_text(textwrap.dedent(body), encoding="utf-8")
    return f"{tmp_path / 'myplant.py'}:P"


_GOOD = """
    from canrig.rig_sim.encoders import AbsoluteEncoder

    class P:
        Params = None
        node_ids = {nodes}
        feedback_role = {role!r}
        max_step_s = 1e-3

        def __init__(self, params):
            self.encoders = {encoders}
            self.peak_torque_nm = {peaks}

        def initial_state(self):
            return [0.0, 0.0]

        def derivatives(self, t, x, torques):
            return {derivatives}

        def sensor_angles(self, x):
            return tuple((x[0],) for _ in self.node_ids)
"""


def _good(**changes) -> str:
    fields = {
        "nodes": (1, 2),
        "role": "joint_position",
        "encoders": "((AbsoluteEncoder(65536),), (AbsoluteEncoder(65536),))",
        "peaks": (10.0, 10.0),
        "derivatives": "[x[1], torques[0] + torques[1]]",
    }
    fields.update(changes)
    return _GOOD.format(**fields)


def test_a_plug_in_with_the_arm_s_feedback_is_served_on_the_arm_s_frames(tmp_path):
    spec = _plant_file(tmp_path, _good())
    rig = RigNode(rig_setup_from_doc({"run": {"plant": spec}}))
    inbox = list(rig.boot())

    def send(msg):
        inbox.extend(rig.handle(msg))

    counts = plant_master.run(send, lambda t: inbox.pop(0) if inbox else None, "joint_position", (1, 2), 200, 5.0)
    # q'' = tau1 + tau2 = 10 Nm from t = 1 ms (RK4 is exact on it): q(t_k) = 5 (t_k - 1 ms)^2
    want = [math.floor(5.0 * (max(0, k - 1) * 1e-3) ** 2 * 65536 / (2 * math.pi)) for k in range(200)]
    assert max(abs(c[0] - w) for c, w in zip(counts, want)) <= 1 and counts[-1][0] > 2000
    assert [c[0] for c in counts] == [c[1] for c in counts]  # both joints report x[0], in JOINT_POSITION_1 and _2
    assert rig.faults == []


@pytest.mark.parametrize(
    ("changes", "expected"),
    [
        ({"nodes": (3,)}, "P.node_ids = (3,): must be a tuple of distinct drive nodes of (1, 2)"),
        ({"nodes": ()}, "P.node_ids = (): must be a tuple"),
        ({"role": "velocity"}, "P.feedback_role = 'velocity': must be one of encoders, joint_position"),
        (
            {"nodes": (1,)},
            "P.node_ids = (1,): feedback_role 'joint_position' is served on the DBC's 'arm2' bus layout, "
            "whose drives are nodes (1, 2)",
        ),
        (
            {"role": "encoders"},
            "P.node_ids = (1, 2): feedback_role 'encoders' is served on the DBC's 'sea' bus layout, "
            "whose drives are nodes (1,)",
        ),
        ({"encoders": "((AbsoluteEncoder(4096),),)"}, "P.encoders must be a tuple with one tuple of encoders per node"),
        (
            {"encoders": "((AbsoluteEncoder(4096), AbsoluteEncoder(4096)), (AbsoluteEncoder(4096),))"},
            "P.encoders of node 1: joint_position reports 1 encoder(s)",
        ),
        (
            {"encoders": "((AbsoluteEncoder(1 << 25),), (AbsoluteEncoder(4096),))"},
            "P.encoders of node 1: 33554432 counts per turn exceed the 24-bit joint_position",
        ),
        ({"peaks": (5.0,)}, "P.peak_torque_nm = (5.0,): must be a tuple of torques > 0 (Nm), one per node"),
        ({"derivatives": "[x[1]]"}, "P.derivatives at the initial state: [0.0], want 2 finite numbers"),
        ({"derivatives": "[x[1], float('nan')]"}, "P.derivatives at the initial state: [0.0, nan]"),
        ({"derivatives": "[1 / 0, 0.0]"}, "P at its initial state raised ZeroDivisionError: division by zero"),
    ],
)
def test_a_plug_in_that_breaks_the_protocol_is_one_line_naming_the_member(tmp_path, changes, expected):
    spec = _plant_file(tmp_path, _good(**changes))
    with pytest.raises(PluginError) as err:
        make_plant(spec)
    assert str(err.value).startswith(f"plant {spec!r}: {expected}") and "\n" not in str(err.value)


def test_a_plug_in_s_params_must_be_a_frozen_dataclass(tmp_path):
    body = "from dataclasses import dataclass\n\n@dataclass\nclass Loose:\n    k: float = 1.0\n"
    spec = _plant_file(tmp_path, body + textwrap.dedent(_good()).replace("    Params = None\n", "    Params = Loose\n"))
    with pytest.raises(PluginError, match=r"P.Params = <class '.*Loose'>: must be a frozen dataclass or None"):
        plant_class(spec)


def test_a_plug_in_that_breaks_the_protocol_is_refused_with_the_configuration(tmp_path):
    spec = _plant_file(tmp_path, _good(peaks=(1.0, 0.0)))
    with pytest.raises(ConfigError) as err:
        rig_setup_from_doc({"run": {"plant": spec}})
    assert str(err.value) == (
        f"run.plant: plant {spec!r}: P.peak_torque_nm = (1.0, 0.0): must be a tuple of torques > 0 (Nm), one per node"
    )


def test_a_plug_in_without_a_member_is_named_when_it_is_loaded(tmp_path):
    spec = _plant_file(tmp_path, _good().replace("        max_step_s = 1e-3\n", ""))
    with pytest.raises(PluginError, match=r"class P has no 'max_step_s' \(the plant protocol needs it\)"):
        plant_class(spec)


def test_rig_plant_is_validated_like_every_table(tmp_path):
    cfg = tmp_path / "rig.toml"
    cfg.write_text(f'[run]\nplant = "{PENDULUM}"\n\n[rig.plant]\ngear_ratio = 10.0\nlength_m = 1.0\n')
    with pytest.raises(ConfigError) as err:
        _setup(cfg)
    assert str(err.value).startswith(f"{cfg}:6: unknown key rig.plant.length_m (valid keys of [rig.plant]: ")
    cfg.write_text(f'[run]\nplant = "{PENDULUM}"\n\n[rig.plant]\nencoder_lines = 333\ngear_ratio = 0.3\n')
    with pytest.raises(ConfigError, match=r":6: rig.plant.gear_ratio = 0.3: 4 x encoder_lines x gear_ratio must be"):
        _setup(cfg)
    cfg.write_text('[run]\nplant = "nowhere.py:Pendulum"\n')
    with pytest.raises(ConfigError, match=r":2: run.plant: plant 'nowhere.py:Pendulum': no file nowhere.py"):
        _setup(cfg)


def _setup(cfg: Path) -> RigSetup:
    doc, source = read_toml(cfg)
    return rig_setup_from_doc(doc, file=cfg, source=source)


def test_a_registered_plant_takes_rig_plant_or_its_own_table_not_both():
    assert rig_setup_from_doc({"rig": {"plant": {"gravity_nm": 5.0}}}).plant_params.gravity_nm == 5.0
    assert rig_setup_from_doc({"rig": {"sea": {"gravity_nm": 4.0}}}).plant_params.gravity_nm == 4.0
    assert rig_setup_from_doc({"rig": {"arm2": {"gravity_1_nm": 1.0}}}).plant == "sea"  # another plant's: ignored
    with pytest.raises(ConfigError, match=r"rig\.plant and rig\.sea both given"):
        rig_setup_from_doc({"rig": {"plant": {}, "sea": {}}})


def test_the_effective_configuration_of_a_plug_in_reads_back_the_same():
    setup = rig_setup_from_doc({"run": {"plant": PENDULUM}, "rig": {"plant": {"gear_ratio": 80.0}}})
    doc = {"run": {"plant": PENDULUM}, **setup.to_doc()}
    assert doc["rig"]["plant"]["gear_ratio"] == 80.0 and "sea" not in doc["rig"]
    again = rig_setup_from_doc(doc)
    assert again.plant_params == setup.plant_params and again.rig == setup.rig


def test_a_plant_without_parameters_refuses_a_table(tmp_path):
    spec = _plant_file(tmp_path, _good())
    with pytest.raises(ConfigError, match=r"rig.plant: plant .* takes no parameters \(its Params is None\)"):
        rig_setup_from_doc({"run": {"plant": spec}, "rig": {"plant": {"gain": 1.0}}})


def test_param_spread_scales_the_pendulum_s_uncertain_fields():
    setup = rig_setup_from_doc({"run": {"plant": PENDULUM, "seed": 3}, "rig": {"param_spread": 0.2}})
    params = RigNode(setup).plant.params
    nominal = setup.plant_params
    assert params.gear_ratio == nominal.gear_ratio and params.gravity_nm != nominal.gravity_nm
    assert abs(params.gravity_nm / nominal.gravity_nm - 1) <= 0.2


def test_canrig_rig_help_names_the_plug_in_forms():
    out = subprocess.run(
        [sys.executable, "-m", "canrig.tools.cli.main", "rig", "--help"], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0
    text = " ".join(out.stdout.split())
    assert "FILE.py:CLASS or module:CLASS" in text and "arm2, sea" in text and "[rig.plant]" in text


def test_canrig_rig_refuses_a_bad_spec_in_one_line_with_status_2(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "canrig.tools.cli.main", "rig", "--plant", "nope.py:X", "-i", "virtual"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp_path,
    )
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [
        f"canrig rig: error: run.plant: plant 'nope.py:X': no file nope.py (from {tmp_path})"
    ]


def test_a_plant_registered_by_an_installed_package_is_found_by_name(tmp_path):
    """A distribution on sys.path with an entry point in canrig.plants (what pip installs)."""
    (tmp_path / "pendpkg").mkdir()
    (tmp_path / "pendpkg" / "__init__.py").write_text((ROOT / "examples" / "pendulum.py").read_text())
    info = tmp_path / "pendpkg-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: pendpkg\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[canrig.plants]\npendulum = pendpkg:Pendulum\n")
    code = (
        "from canrig.rig_sim.config import rig_setup_from_doc\n"
        "from canrig.rig_sim.node import RigNode\n"
        "from canrig.rig_sim.plants import plant_names\n"
        "rig = RigNode(rig_setup_from_doc({'run': {'plant': 'pendulum'}, 'rig': {'pendulum': {'gear_ratio': 20.0}}}))\n"
        "print(plant_names(), type(rig.plant).__module__, rig.plant.params.gear_ratio)\n"
    )
    env = {"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["['arm2',", "'pendulum',", "'sea']", "pendpkg", "20.0"]


def test_sea_and_arm2_come_through_the_same_registry():
    from canrig.rig_sim.plants.arm2 import Arm2Plant
    from canrig.rig_sim.plants.sea import SeaPlant

    assert plant_class("sea") is SeaPlant and plant_class("arm2") is Arm2Plant
    node = RigNode(RigSetup(plant="sea", rate_hz=1000.0, seed=0, rig=RigParams(), plant_params=None))
    assert isinstance(node.plant, SeaPlant)  # Params() defaults when none are given
