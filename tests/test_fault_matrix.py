"""The fault matrix: each injected fault with its expected outcome, and the torque invariant.

Every case is a seeded, reproducible lockstep run (tools/measure/faultmatrix.py holds the cases; run
``python -m canrig.tools.measure.faultmatrix`` for the table).
"""

from __future__ import annotations

import pytest
from helpers import NO_PLOT

from canrig.tools.measure.faultmatrix import CASES, run_case


@pytest.mark.parametrize("case", CASES, ids=[c.spec for c in CASES])
def test_fault_outcome(case, tmp_path):
    r = run_case(case, tmp_path / "run")
    m = r["metrics"]
    assert r["outcome"] == case.outcome, r["what"]
    assert r["injected"] > 0, "the seed must make the fault happen at least once"
    # the invariant: whatever happened, the commanded torque never exceeded the limit
    assert r["peak_torque_nm"] <= r["torque_limit_nm"]
    if case.outcome == "tolerated":
        assert r["exit_code"] == 0 and m["faults"] == []
        if not case.spec.startswith("spike"):
            assert r["counted"] == r["injected"], "frames lost must reconcile with frames counted"
        else:
            assert r["counted"] == 1
    else:
        assert r["exit_code"] == 1
        assert r["detection_ticks"] is not None and r["detection_ticks"] <= case.max_detection_ticks
        # the safe stop: zero torque, then the drives disabled
        assert m["frames"]["sent"].get("CONTROLWORD_1", 0) >= 4


def test_drive_command_timeout_zeroes_torque_in_three_periods(tmp_path):
    case = next(c for c in CASES if c.spec.startswith("ctrl:burst"))
    m = run_case(case, tmp_path / "run")["metrics"]
    (fault,) = m["rig"]["faults"]
    assert fault["reason"] == "command_timeout" and fault["code"] == "0x8250"
    assert fault["periods_to_zero_torque"] == 3
    assert m["faults"][0]["reason"] == "emcy"


def test_same_seed_same_faults(tmp_path):
    case = CASES[0]
    a = run_case(case, tmp_path / "a")["metrics"]
    b = run_case(case, tmp_path / "b")["metrics"]
    c = run_case(case, tmp_path / "c", seed=2)["metrics"]
    assert a["trace_digest"] == b["trace_digest"] and a["faults_injected"] == b["faults_injected"]
    assert c["trace_digest"] != a["trace_digest"]


def test_arm_encoder_spike_is_rejected_and_held(tmp_path):
    from canrig.tools.run import session
    from canrig.tools.run.config import resolve

    out = session.run(
        resolve(
            None,
            {
                "plant": "arm2",
                "law": "atan",
                "duration_s": 1.0,
                "seed": 1,
                "faults": ("spike=0.5:20000@JOINT_POSITION_2",),
            },
        ),
        tmp_path / "arm",
        options=NO_PLOT,
    )
    m = out.metrics
    assert out.exit_code == 0 and m["faults_injected"] == {"rig:spike": 1}
    assert m["frames"]["rejected"] == {"implausible": 1} and m["held_ticks"] == 1
