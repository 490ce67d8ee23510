"""The drive's watchdogs: controller heartbeat lost (EMCY 0x8130) and SYNC loss in real time.

The heartbeat consumer counts SYNC periods, so it is tested exactly, in lockstep, through a whole
run (the controller then sees the EMCY and stops safely). The SYNC-loss watchdog runs on wall
time in the rig's I/O layer; it is tested with the rig serving a real virtual bus in a thread and
waits on the EMCY frame (an event), never on a fixed sleep.
"""

from __future__ import annotations

import threading
import time
import uuid
from collections.abc import Callable

import can
import pytest
from helpers import canrig_node

from canrig.dbc.canopen import NMT, Controlword, EmcyCode, NmtState
from canrig.dbc.codec import get_codec
from canrig.dbc.e2e import sync_counter
from canrig.firmware_py.encode import CommandFrames
from canrig.rig_sim.config import RigParams, RigSetup
from canrig.rig_sim.node import RigNode
from canrig.rig_sim.objects import store_profile
from canrig.rig_sim.plants.sea import SeaParams
from canrig.rig_sim.service import RigService

TX = CommandFrames((1,))
CODEC = get_codec()


def _sdo_write_u8(node: RigNode, index: int, subindex: int, value: int) -> None:
    """An expedited SDO download of one byte (CiA 301), answered with its confirmation."""
    request = can.Message(
        arbitration_id=0x601,
        data=bytes([0x2F, index & 0xFF, index >> 8, subindex, value, 0, 0, 0]),
        is_extended_id=False,
    )
    (answer,) = node.handle(request)
    assert answer.arbitration_id == 0x581 and answer.data[:4] == bytes([0x60, index & 0xFF, index >> 8, subindex])


def _start_and_enable(send: Callable[[can.Message], object]) -> None:
    """NMT start, then drive 1's CiA 402 enable sequence, through *send* (a node's ``handle`` or a
    bus's ``send``)."""
    send(TX.nmt(NMT.start))
    for cw in (Controlword.shutdown, Controlword.switch_on, Controlword.enable_operation):
        send(TX.controlword(1, int(cw), 0))


def _enabled(timeout_syncs: int) -> RigNode:
    """A drive whose master said, over SDO in PRE-OPERATIONAL, that it runs in lockstep (0x2F10 = 1),
    so the drive counts its heartbeat consumer in SYNCs; the consumer time 0x1016:01 is the power-on
    value from [rig] heartbeat_timeout_syncs (a controller's bring-up writes its own instead)."""
    node = canrig_node(
        RigSetup(
            plant="sea",
            rate_hz=1000.0,
            seed=0,
            rig=RigParams(heartbeat_timeout_syncs=timeout_syncs),
            plant_params=SeaParams(),
        )
    )
    node.boot()
    _sdo_write_u8(node, 0x2F10, 0, 1)
    node.handle(TX.nmt(NMT.start))
    assert node.watchdogs[1].heartbeat_timeout == timeout_syncs  # armed, in SYNCs
    for cw in (Controlword.shutdown, Controlword.switch_on, Controlword.enable_operation):
        node.handle(TX.controlword(1, int(cw), 0))
    return node


def _ticks(node: RigNode, ticks: range, heartbeat_every: int) -> list:
    out = []
    for k in ticks:
        out.append(node.handle(TX.sync(sync_counter(k))))
        node.handle(TX.torque(1, 0.5, sync_counter(k)))
        if k % heartbeat_every == 0:
            node.handle(TX.heartbeat(NmtState.operational))
    return out


def test_controller_heartbeat_lost_faults_the_drive_with_emcy_0x8130():
    """The controller's heartbeat goes out at tick 0 only; the drive allows 50 SYNCs without one, so
    the 51st SYNC after it (tick 51) faults the drive: zero torque, EMCY 0x8130, STATUS in FAULT."""
    node = _enabled(50)
    out = _ticks(node, range(60), heartbeat_every=1000)
    names = [[CODEC.by_id[m.arbitration_id].name for m in frames] for frames in out]
    assert all("EMCY_1" not in n for n in names[:51])
    assert names[51][:2] == ["EMCY_1", "STATUS_1"]
    code, _register, counter, periods = CODEC["EMCY_1"].decode(out[51][0].data)
    # the EMCY's counter is the last SYNC the drive saw before the fault (the DBC's definition):
    # the fault is found while handling SYNC 51, so it names SYNC 50's counter
    assert (code, counter, periods) == (EmcyCode.heartbeat_error, sync_counter(50), 0)
    (fault,) = node.faults
    assert (fault.reason.value, fault.time_s, fault.node) == ("heartbeat_lost", pytest.approx(0.051), 1)
    assert node.drives[1].torque_nm == 0.0 and not node.drives[1].enabled


def test_a_heartbeat_exactly_at_the_timeout_keeps_the_drive_running():
    """Boundary: a heartbeat every 50 ticks against a 50-SYNC timeout never lets it run out."""
    node = _enabled(50)
    _ticks(node, range(400), heartbeat_every=50)
    assert node.faults == [] and node.drives[1].enabled
    node = _enabled(50)  # one SYNC more between heartbeats: it runs out
    _ticks(node, range(400), heartbeat_every=51)
    assert [f.reason.value for f in node.faults] == ["heartbeat_lost"] and not node.drives[1].enabled


def test_heartbeat_consumer_off_never_faults():
    node = canrig_node(
        RigSetup(
            plant="sea", rate_hz=1000.0, seed=0, rig=RigParams(heartbeat_timeout_syncs=0), plant_params=SeaParams()
        )
    )
    node.boot()
    _start_and_enable(node.handle)
    for k in range(1000):
        node.handle(TX.sync(sync_counter(k)))
        node.handle(TX.torque(1, 0.5, sync_counter(k)))
    assert node.faults == [] and node.drives[1].enabled


# -- SYNC loss while other frames keep coming ---------------------------------------------------------
def test_sync_loss_is_detected_under_steady_non_sync_traffic():
    """The controller stops sending SYNC but the bus stays busy (its heartbeat, another node's
    frames, every 2 ms). The rig must still fault its enabled drive after 10 SYNC periods of wall
    time (100 ms at 100 Hz), with EMCY 0x8100. The rig's receive poll is set to 0.5 s, so a frame
    always arrives before the poll runs out: the check cannot rely on a receive timeout."""
    channel = f"syncloss-{uuid.uuid4().hex[:8]}"
    rig_bus, ctrl = (can.Bus(interface="virtual", channel=channel) for _ in range(2))
    setup = RigSetup(
        plant="sea", rate_hz=100.0, seed=0, rig=RigParams(heartbeat_timeout_syncs=0), plant_params=SeaParams()
    )
    service = RigService(rig_bus, canrig_node(setup), sync_timeout_s=10 / setup.rate_hz)
    stop, quiet = threading.Event(), threading.Event()
    server = threading.Thread(target=service.serve, args=(stop, 0.5), name="rig", daemon=True)
    server.start()

    def chatter() -> None:
        other = can.Message(arbitration_id=0x123, data=b"\x00", is_extended_id=False)  # not in the DBC
        while not quiet.is_set():
            ctrl.send(TX.heartbeat(NmtState.operational))
            ctrl.send(other)
            time.sleep(0.002)

    traffic = threading.Thread(target=chatter, name="chatter", daemon=True)
    try:
        service.start()
        _start_and_enable(ctrl.send)
        for k in range(5):
            ctrl.send(TX.sync(sync_counter(k)))
            ctrl.send(TX.torque(1, 0.0, sync_counter(k)))
        # the drive is enabled and the watchdog armed once the rig answers tick 4 with its encoder frame
        _wait_for(ctrl, lambda m: m.arbitration_id == CODEC["ENCODERS_1"].frame_id and m.data[6] == sync_counter(4))
        traffic.start()
        emcy = _wait_for(ctrl, lambda m: m.arbitration_id == CODEC["EMCY_1"].frame_id, timeout_s=30.0)
        assert traffic.is_alive(), "the traffic stopped: the test no longer tests steady traffic"
        assert CODEC["EMCY_1"].decode(emcy.data)[0] == EmcyCode.sync_timeout
        (fault,) = service.node.faults
        assert fault.reason.value == "sync_loss" and fault.periods_to_zero_torque >= 10
        assert service.node.drives[1].torque_nm == 0.0
    finally:
        quiet.set()
        stop.set()
        server.join(10)
        if traffic.is_alive():
            traffic.join(10)
        rig_bus.shutdown()
        ctrl.shutdown()


def _wait_for(bus: can.BusABC, pred, timeout_s: float = 30.0) -> can.Message:
    """The first frame on *bus* matching *pred* (an event), within a generous *timeout_s*."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        msg = bus.recv(0.1)
        if msg is not None and pred(msg):
            return msg
    raise AssertionError(f"no matching frame within {timeout_s:g} s")


# -- the heartbeat consumer across masters ------------------------------------------------------------
def _run_once(ctrl: can.BusABC, node: RigNode, first_beat_after: int) -> None:
    """One master's start against a standalone rig: reset communication, NMT start, the enable
    sequence, five SYNCs with their torque; its first heartbeat after SYNC *first_beat_after*. Then
    reads the statusword over SDO and waits for the answer (an event: the rig handles its frames in
    order, so it has handled every frame before). Reset communication restores the stock mapping;
    canrig's is stored again once the boot-up is out (the rig idles in its receive then), standing in
    for the bring-up's SDO writes."""
    ctrl.send(TX.nmt(NMT.reset_communication))
    _wait_for(ctrl, lambda m: m.arbitration_id == 0x701 and m.data[:1] == b"\x00")  # its boot-up
    store_profile(node)
    _start_and_enable(ctrl.send)
    for k in range(5):
        ctrl.send(TX.sync(sync_counter(k)))
        ctrl.send(TX.torque(1, 0.0, sync_counter(k)))
        if k == first_beat_after:
            ctrl.send(TX.heartbeat(NmtState.operational))
    ctrl.send(can.Message(arbitration_id=0x601, data=bytes([0x40, 0x41, 0x60, 0, 0, 0, 0, 0]), is_extended_id=False))
    _wait_for(ctrl, lambda m: m.arbitration_id == 0x581 and m.data[1:3] == bytes([0x41, 0x60]))


def test_a_second_master_is_not_faulted_by_the_first_ones_old_heartbeat():
    """A standalone rig serves one run, then another. CiA 301: the heartbeat consumer is armed by the
    first heartbeat after it is (re)configured, and NMT reset communication reconfigures it. The
    second master's first heartbeat comes two SYNCs after its enable, well within the consumer time
    (1 s); the first master's last heartbeat is older than that and must not count against it."""
    channel = f"hbtwice-{uuid.uuid4().hex[:8]}"
    rig_bus, ctrl = (can.Bus(interface="virtual", channel=channel) for _ in range(2))
    setup = RigSetup(
        plant="sea", rate_hz=100.0, seed=0, rig=RigParams(heartbeat_timeout_syncs=100), plant_params=SeaParams()
    )
    service = RigService(rig_bus, canrig_node(setup))
    stop = threading.Event()
    server = threading.Thread(target=service.serve, args=(stop, 0.05), name="rig", daemon=True)
    server.start()
    try:
        service.start()
        _run_once(ctrl, service.node, first_beat_after=0)
        ctrl.send(TX.controlword(1, int(Controlword.shutdown), 0))
        ctrl.send(TX.nmt(NMT.enter_pre_operational))
        time.sleep(1.2)  # the first master's last heartbeat ages past the 1 s consumer time
        _run_once(ctrl, service.node, first_beat_after=2)
        assert service.node.faults == [] and service.node.drives[1].enabled
    finally:
        stop.set()
        server.join(10)
        rig_bus.shutdown()
        ctrl.shutdown()
