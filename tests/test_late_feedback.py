"""A feedback frame that comes late, after the next SYNC (a real-time deadline miss), in both profiles.

With the SYNC counter (profile ``canrig``) the controller knows the frame belongs to the previous
tick and rejects it as stale. Without (``cia402``) it counts: the drive sends one feedback frame per
SYNC, in order, so after a tick that completed without its frame the next frame to arrive is the
owed one, and is rejected as stale too. Both profiles then hold the same command and give the same
samples. The late frame is made by the rig's I/O here, deterministically, in lockstep.
"""

from __future__ import annotations

import uuid

import can
import pytest
from helpers import canrig_node

from canrig.firmware_py.config import build_app, controller_setup_from_doc
from canrig.firmware_py.loop import LockstepLoop
from canrig.rig_sim.config import rig_setup_from_doc

LATE_TICK = 50


def _run(profile: str) -> tuple[list[tuple[float, ...]], dict[str, int], int]:
    channel = f"late-{uuid.uuid4().hex[:8]}"
    ctrl, rig_bus = (can.Bus(interface="virtual", channel=channel) for _ in range(2))
    try:
        setup = controller_setup_from_doc({"run": {"rate_hz": 1000.0, "profile": profile}})
        app = build_app(setup)
        node = canrig_node(rig_setup_from_doc({}))
        for msg in node.boot():
            rig_bus.send(msg)
        state = {"syncs": 0, "held": None}

        def idle() -> int:
            handled = 0
            while (msg := rig_bus.recv(0.0)) is not None:
                handled += 1
                if msg.arbitration_id == 0x080:
                    state["syncs"] += 1
                    if state["held"] is not None:  # the late frame goes out just after the next SYNC
                        rig_bus.send(state["held"])
                        state["held"] = None
                for out in node.handle(msg):
                    if out.arbitration_id == 0x181 and state["syncs"] == LATE_TICK + 1 and state["held"] is None:
                        state["held"] = out
                        continue
                    rig_bus.send(out)
            return handled

        loop = LockstepLoop(
            ctrl, app, rate_hz=1000.0, ticks=150, params=setup.controller, idle=idle, bringup=setup.bringup
        )
        res = loop.run()
        assert not res.faults
        return res.rows, dict(res.frames_rejected), res.held_ticks
    finally:
        ctrl.shutdown()
        rig_bus.shutdown()


@pytest.mark.parametrize("profile", ["canrig", "cia402"])
def test_a_late_feedback_frame_is_rejected_as_stale(profile):
    rows, rejected, held = _run(profile)
    assert rejected == {"stale": 1} and held == 1
    reference, _, _ = _run("canrig")
    assert rows == reference
