"""Property tests: arbitrary frames and bytes into the controller's and the rig's receive paths.

No exception, bounded output, every frame accounted for (accepted, rejected by reason, or not
addressed to the receiver).
"""

from __future__ import annotations

import uuid

import can
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dbc.canopen import NMT, Controlword
from dbc.codec import get_codec
from firmware_py.config import build_app, controller_setup_from_doc
from firmware_py.encode import CommandFrames
from firmware_py.loop import LockstepLoop
from rig_sim.config import RigParams, RigSetup
from rig_sim.node import RigNode
from rig_sim.plants.sea import SeaParams
from rig_sim.service import RigService

KNOWN_IDS = sorted(get_codec().by_id)

frames = st.builds(
    lambda fid, data, ext, rtr, err: can.Message(
        arbitration_id=fid if not ext else fid | 0x10000000, data=b"" if rtr else data, is_extended_id=ext,
        is_remote_frame=rtr, is_error_frame=err, dlc=len(data) if not rtr else min(8, len(data))),
    st.one_of(st.sampled_from(KNOWN_IDS), st.integers(0, 0x7FF)),
    st.binary(min_size=0, max_size=8),
    st.booleans(), st.booleans(), st.booleans(),
)


def enabled_rig() -> RigNode:
    node = RigNode(RigSetup(plant="sea", rate_hz=1000.0, seed=0, rig=RigParams(), plant_params=SeaParams()))
    tx = CommandFrames((1,))
    node.boot()
    node.handle(tx.nmt(NMT.start))
    for cw in (Controlword.shutdown, Controlword.switch_on, Controlword.enable_operation):
        node.handle(tx.controlword(1, int(cw), 0))
    return node


@settings(max_examples=300, deadline=None)
@given(st.lists(frames, max_size=40))
def test_rig_receive_path_never_raises_and_counts_everything(batch):
    node = enabled_rig()
    before = sum(node.rx.values()) + sum(node.rejected.values()) + node.ignored
    for msg in batch:
        for out in node.handle(msg):
            mc = get_codec().by_id[out.arbitration_id]  # replies are contract frames
            mc.decode(out.data)
    after = sum(node.rx.values()) + sum(node.rejected.values()) + node.ignored
    assert after - before == len(batch)
    for drive in node.drives.values():
        assert abs(drive.torque_nm) <= drive.peak_torque_nm


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.integers(0, 199), frames), max_size=60))
def test_controller_receive_path_under_garbage(garbage):
    """A closed loop with arbitrary frames from a third node mixed in: it never raises, every frame
    it receives is accounted for, and the commanded torque stays within the limit."""
    channel = f"fuzz-{uuid.uuid4().hex[:8]}"
    ctrl, rig_bus, noise = (can.Bus(interface="virtual", channel=channel) for _ in range(3))
    try:
        setup = controller_setup_from_doc({"run": {"rate_hz": 1000.0}})
        app = build_app(setup)
        rig = RigService(rig_bus, RigNode(RigSetup(plant="sea", rate_hz=1000.0, seed=0, rig=RigParams(),
                                                   plant_params=SeaParams())))
        rig.start()
        by_tick: dict[int, list[can.Message]] = {}
        for k, msg in garbage:
            by_tick.setdefault(k, []).append(msg)
        sent_garbage = []
        state = {"k": 0}

        def progress(k, _total):
            state["k"] = k

        def idle():
            for msg in by_tick.pop(state["k"], []):
                noise.send(msg)
                sent_garbage.append(msg)
            return rig.service()

        loop = LockstepLoop(ctrl, app, rate_hz=1000.0, ticks=200, params=setup.controller, idle=idle,
                            progress=progress, progress_every=1)
        res = loop.run()
        accounted = sum(res.frames_received.values()) + sum(res.frames_rejected.values()) + res.frames_ignored
        rig_sent = sum(rig.tx.values())
        assert accounted == rig_sent + len(sent_garbage)
        cmd = app.columns.index("tau_cmd_nm")
        assert all(abs(row[cmd]) <= app.task.torque_limit_nm for row in res.rows)
    finally:
        for b in (ctrl, rig_bus, noise):
            b.shutdown()
