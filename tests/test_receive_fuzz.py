"""Property tests: arbitrary frames and bytes into the controller's and the rig's receive paths.

No exception, bounded output, every frame accounted for (accepted, rejected by reason, or not
addressed to the receiver).
"""

from __future__ import annotations

import re
import uuid

import can
from helpers import canrig_node
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from canrig.dbc.canopen import NMT, Controlword
from canrig.dbc.codec import get_codec
from canrig.dbc.e2e import sync_counter
from canrig.firmware_py.config import build_app, controller_setup_from_doc
from canrig.firmware_py.encode import CommandFrames
from canrig.firmware_py.loop import LockstepLoop
from canrig.rig_sim.config import RigParams, RigSetup
from canrig.rig_sim.node import RigNode
from canrig.rig_sim.plants.sea import SeaParams
from canrig.rig_sim.service import RigService

KNOWN_IDS = sorted(get_codec().by_id)
CODEC = get_codec()
#: Mostly data frames: a remote, extended or error flag on about one frame in eight each.
_rare = st.sampled_from([False] * 7 + [True])

#: Arbitrary bytes under any id: most protected ids then fail their CRC or DLC.
garbage = st.builds(
    lambda fid, data, ext, rtr, err: can.Message(
        arbitration_id=fid if not ext else fid | 0x10000000,
        data=b"" if rtr else data,
        is_extended_id=ext,
        is_remote_frame=rtr,
        is_error_frame=err,
        dlc=len(data) if not rtr else min(8, len(data)),
    ),
    st.one_of(st.sampled_from(KNOWN_IDS), st.integers(0, 0x7FF)),
    st.binary(min_size=0, max_size=8),
    _rare,
    _rare,
    _rare,
)


def _signal_value(mc, i: int, draw_int: int):
    """A value of signal *i* of *mc* within its DBC range, on its raw grid (from an integer draw)."""
    lo, hi = mc.ranges[i]
    sig = mc.message.get_signal_by_name(mc.signals[i])
    raw_lo, raw_hi = round((lo - sig.offset) / sig.scale), round((hi - sig.offset) / sig.scale)
    raw = raw_lo + draw_int % (raw_hi - raw_lo + 1)
    return raw * sig.scale + sig.offset if sig.scale != 1 or sig.offset else int(raw)


#: Frames that keep the contract (right DLC, valid CRC, values in range) with arbitrary values: they
#: pass decoding and reach the receivers' logic (SYNC counters, stale and duplicate feedback,
#: implausible jumps, EMCY, statuswords, NMT, controlwords).
contract = st.builds(
    lambda name, draws: can.Message(
        arbitration_id=CODEC[name].frame_id,
        data=CODEC[name].encode(
            tuple(_signal_value(CODEC[name], i, d) for i, d in zip(range(len(CODEC[name].signals)), draws))
        ),
        is_extended_id=False,
    ),
    st.sampled_from(sorted(CODEC.by_name)),
    st.lists(st.integers(0, 2**40), min_size=8, max_size=8),
)

frames = st.one_of(garbage, contract)


def enabled_rig() -> RigNode:
    node = canrig_node(RigSetup(plant="sea", rate_hz=1000.0, seed=0, rig=RigParams(), plant_params=SeaParams()))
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

    def counted() -> int:
        # a frame that decoded but whose value the rig refuses (a SYNC counter or NMT command out of
        # range) is counted as received *and* under "range"; every other reason is a decode failure
        return sum(node.rx.values()) + sum(v for k, v in node.rejected.items() if k != "range") + node.ignored

    before = counted()
    for msg in batch:
        for out in node.handle(msg):
            mc = get_codec().by_id[out.arbitration_id]  # replies are contract frames
            mc.decode(out.data)
    assert counted() - before == len(batch)
    for drive in node.drives.values():
        assert abs(drive.torque_nm) <= drive.peak_torque_nm


#: How a closed loop under garbage may end: completed, or one of the supervisor's documented faults.
ENDINGS = {"emcy", "drive_fault", "feedback_lost", "implausible_status", "enable_refused", "watchdog"}


def _closed_loop(injected: dict[int, list[can.Message]], ticks: int = 200):
    """The controller against the rig on a virtual bus, a third node sending *injected* frames at
    the ticks given (built at that tick by a callable, or as they are)."""
    channel = f"fuzz-{uuid.uuid4().hex[:8]}"
    ctrl, rig_bus, noise = (can.Bus(interface="virtual", channel=channel) for _ in range(3))
    try:
        setup = controller_setup_from_doc({"run": {"rate_hz": 1000.0}})
        app = build_app(setup)
        rig = RigService(
            rig_bus,
            canrig_node(RigSetup(plant="sea", rate_hz=1000.0, seed=0, rig=RigParams(), plant_params=SeaParams())),
        )
        rig.start()
        sent_garbage: list[can.Message] = []
        state = {"k": 0}

        def progress(k, _total):
            state["k"] = k

        def idle():
            for item in injected.pop(state["k"], []):
                msg = item(state["k"]) if callable(item) else item
                noise.send(msg)
                sent_garbage.append(msg)
            return rig.service()

        loop = LockstepLoop(
            ctrl,
            app,
            rate_hz=1000.0,
            ticks=ticks,
            params=setup.controller,
            idle=idle,
            progress=progress,
            progress_every=1,
        )
        res = loop.run()
        rig.service()  # what the rig still has to answer
        leftover = 0  # frames the controller never took in (it stopped receiving after a fault)
        while ctrl.recv(0.0) is not None:
            leftover += 1
        return loop, app, res, rig, sent_garbage, leftover
    finally:
        for b in (ctrl, rig_bus, noise):
            b.shutdown()


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.integers(0, 199), frames), max_size=60))
def test_controller_receive_path_under_garbage(garbage):
    """A closed loop with arbitrary frames from a third node mixed in: it never raises, every frame
    it receives is accounted for, the commanded torque stays within the limit, and the run either
    completes or ends on a documented fault, through the safe stop."""
    by_tick: dict[int, list[can.Message]] = {}
    for k, msg in garbage:
        by_tick.setdefault(k, []).append(msg)
    loop, app, res, rig, sent_garbage, leftover = _closed_loop(by_tick)
    # every frame is counted once as received (it decoded), rejected at decoding, or ignored; a
    # decoded frame the loop then refuses (stale, duplicate, implausible) is counted as received
    # *and* under that reason, so received counts reconcile with what the rig sent
    after_decoding = ("stale", "duplicate", "implausible")
    rejected_at_decoding = sum(v for k, v in res.frames_rejected.items() if k not in after_decoding)
    accounted = sum(res.frames_received.values()) + rejected_at_decoding + res.frames_ignored
    assert accounted + leftover == sum(rig.tx.values()) + len(sent_garbage)
    cmd = app.columns.index("tau_cmd_nm")
    assert all(abs(row[cmd]) <= app.task.torque_limit_nm for row in res.rows)
    if res.refused is not None:
        # a third node's frame during the bring-up (an NMT start puts the drive in operational
        # before its PDOs are mapped; a crafted SDO answer) makes the drive's answer refuse the
        # configuration: the run refuses to start, naming the object, and commands no torque
        assert re.match(r"node 1: 0x[0-9A-F]{4}:[0-9A-F]{2} ", res.refused), res.refused
        assert res.ticks == 0 and res.frames_sent["TORQUE_COMMAND_1"] == 0
    elif res.faults:
        assert str(res.faults[0].reason) in ENDINGS, res.faults[0]
        assert loop.supervisor.phase.value == "safe_stop"
    else:
        assert res.ticks + res.held_ticks == 200 and loop.supervisor.phase.value == "stopped"


def test_each_rejection_path_is_reached():
    """Crafted frames from a third node, each reaching one path of the controller's receive logic:
    a stale encoder frame (last tick's counter), an implausible one (a jump no motion explains), a
    duplicate of this tick's (plausible: the joint is still near zero) and finally an EMCY, which
    faults the run.

    After the implausible frame the held command goes out at once, without taking in what arrived
    after the decision (so the trace says which ticks held): the rig's own frame of that tick is
    then read after the next SYNC and is stale. After the plausible duplicate the fresh command is
    sent after taking in what had arrived: the rig's own frame is then the duplicate."""
    enc = CODEC["ENCODERS_1"]

    def stale(k):
        return can.Message(
            arbitration_id=enc.frame_id, data=enc.encode((0, 0, sync_counter(k - 1))), is_extended_id=False
        )

    def jump(k):  # arrives before the rig's frame of tick k: taken as feedback, refused as implausible
        return can.Message(
            arbitration_id=enc.frame_id, data=enc.encode((10**6, 0, sync_counter(k))), is_extended_id=False
        )

    def dup(k):  # arrives before the rig's frame of tick k, plausible: the rig's is the duplicate
        return can.Message(arbitration_id=enc.frame_id, data=enc.encode((0, 0, sync_counter(k))), is_extended_id=False)

    def emcy(_k):
        return can.Message(
            arbitration_id=CODEC["EMCY_1"].frame_id,
            data=CODEC["EMCY_1"].encode((0x5000, 1, 0, 7)),
            is_extended_id=False,
        )

    _loop, _app, res, _rig, _sent, _left = _closed_loop({10: [stale], 20: [jump], 30: [dup], 150: [emcy]})
    # the injected one of tick 10, the rig's own of tick 20 (read after the held command) and of
    # tick 150 (read after the EMCY's safe stop, which goes out at once)
    assert res.frames_rejected["stale"] == 3
    assert res.frames_rejected["implausible"] == 1 and res.held_ticks == 1
    assert res.frames_rejected["duplicate"] == 1  # the rig's own frame of tick 30 came second
    (fault,) = res.faults
    assert str(fault.reason) == "emcy" and fault.tick == 150 and fault.node == 1
