"""Every law runs against the rig in both bus profiles, in lockstep and in real time.

At the default rated torque (10 Nm) a thousandth of it is 0.01 Nm, the canrig profile's torque
quantum, so the two profiles give the same samples: what differs is what travels on the bus (no
SYNC counter, no CRC in ``cia402``), not the physics.
"""

from __future__ import annotations

import pytest
from helpers import NO_PLOT, at_a_rate_the_machine_keeps

from canrig.firmware_py.apps import APPS
from canrig.firmware_py.laws.registry import laws_for
from canrig.tools.run import session
from canrig.tools.run.config import resolve

PAIRS = [(plant, law) for plant in APPS for law in laws_for(plant)]


@pytest.mark.parametrize(("plant", "law"), PAIRS)
def test_both_profiles_in_lockstep_give_the_same_samples(tmp_path, plant, law):
    outs = {}
    for profile in ("canrig", "cia402"):
        out = session.run(
            resolve(None, {"plant": plant, "law": law, "duration_s": 0.3, "profile": profile}),
            tmp_path / profile,
            options=NO_PLOT,
        )
        assert out.exit_code == 0, out.metrics["faults"]
        outs[profile] = out
    a, b = ((tmp_path / p / "samples.csv").read_text() for p in ("canrig", "cia402"))
    assert a == b
    assert outs["canrig"].metrics["joints"] == outs["cia402"].metrics["joints"]
    sent = outs["cia402"].metrics["frames"]["sent"]
    assert sent["SDO_REQUEST_1"] > 50 and outs["cia402"].metrics["trace"]["reconciliation"]["ok"]


@pytest.mark.parametrize(("plant", "law"), PAIRS)
def test_both_profiles_in_real_time(tmp_path, plant, law):
    """At 100 Hz, the rig a thread on the virtual bus; on a machine too busy for that, at a lower
    rate (helpers.at_a_rate_the_machine_keeps) rather than skipped."""
    for profile in ("canrig", "cia402"):

        def run(rate, profile=profile):
            overrides = {"plant": plant, "law": law, "duration_s": 0.3, "rate_hz": rate, "profile": profile}
            out = session.run(
                resolve(None, {**overrides, "mode": "realtime", "rig": "inproc", "bus": "virtual"}),
                tmp_path / f"{profile}-{rate:g}",
                options=NO_PLOT,
            )
            m = out.metrics
            return out, (f"{m['deadline_misses']} deadline misses" if m["deadline_misses"] else None)

        rate, out = at_a_rate_the_machine_keeps(run, rates=(100.0, 50.0))
        m = out.metrics
        assert out.exit_code == 0 and m["completed"], m["faults"]
        assert m["ticks"] == round(0.3 * rate)
