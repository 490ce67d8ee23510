"""canrig's direct bus: a python-can interface by entry point, python-can's delivery semantics
without the copy, and the same trace as python-can's virtual bus for every golden run."""

from __future__ import annotations

import json
import threading
import time
import uuid

import can
import pytest
from golden import GOLDEN_DIR, GOLDEN_DURATION_S, pairs
from helpers import NO_PLOT

from canrig.runtime.directbus import INTERFACE, DirectBus


@pytest.fixture
def ch():
    return f"t-{uuid.uuid4().hex[:10]}"


def _msg(i=0x181, data=b"\x01\x02"):
    return can.Message(arbitration_id=i, data=data, is_extended_id=False)


def test_registered_through_the_can_interface_entry_point(ch):
    import can.interfaces

    assert can.interfaces.BACKENDS[INTERFACE] == ("canrig.runtime.directbus", "DirectBus")
    bus = can.Bus(interface=INTERFACE, channel=ch)
    try:
        assert isinstance(bus, DirectBus)
    finally:
        bus.shutdown()


def test_delivers_in_order_to_every_other_connection_without_copy(ch):
    a, b, c = (can.Bus(interface=INTERFACE, channel=ch) for _ in range(3))
    try:
        sent = [_msg(0x100 + i) for i in range(5)]
        for m in sent:
            a.send(m)
        assert [b.recv(0.0) for _ in sent] == sent  # the very objects, in order
        assert [c.recv(0.0) for _ in sent] == sent
        assert a.recv(0.0) is None and b.recv(0.0) is None  # not to the sender
    finally:
        for bus in (a, b, c):
            bus.shutdown()


def test_receive_own_messages_and_other_channels(ch):
    a = can.Bus(interface=INTERFACE, channel=ch, receive_own_messages=True)
    other = can.Bus(interface=INTERFACE, channel=ch + "-x")
    try:
        m = _msg()
        a.send(m)
        assert a.recv(0.0) is m and other.recv(0.0) is None
    finally:
        a.shutdown()
        other.shutdown()


def test_filters_apply(ch):
    a = can.Bus(interface=INTERFACE, channel=ch)
    b = can.Bus(interface=INTERFACE, channel=ch, can_filters=[{"can_id": 0x200, "can_mask": 0x7FF}])
    try:
        a.send(_msg(0x181))
        a.send(_msg(0x200))
        got = b.recv(0.1)
        assert got is not None and got.arbitration_id == 0x200 and b.recv(0.0) is None
    finally:
        a.shutdown()
        b.shutdown()


def test_a_blocked_receiver_is_woken_by_the_next_frame(ch):
    a, b = can.Bus(interface=INTERFACE, channel=ch), can.Bus(interface=INTERFACE, channel=ch)
    got = []
    ready = threading.Event()

    def rx():
        ready.set()
        got.append(b.recv(5.0))

    t = threading.Thread(target=rx)
    t.start()
    ready.wait(5.0)
    time.sleep(0.02)  # let it block (the outcome does not depend on it)
    m = _msg()
    a.send(m)
    t.join(5.0)
    try:
        assert got == [m]
        t0 = time.perf_counter()
        assert b.recv(0.05) is None and time.perf_counter() - t0 >= 0.04  # a timeout still times out
    finally:
        a.shutdown()
        b.shutdown()


def test_closed_connection_raises_and_leaves_the_channel(ch):
    a, b = can.Bus(interface=INTERFACE, channel=ch), can.Bus(interface=INTERFACE, channel=ch)
    b.shutdown()
    a.send(_msg())  # nobody left to receive: fine
    with pytest.raises(can.CanOperationError):
        b.send(_msg())
    with pytest.raises(can.CanOperationError):
        b.recv(0.0)
    a.shutdown()
    a.shutdown()  # idempotent


@pytest.mark.parametrize("plant,law", pairs())
def test_every_golden_run_gives_its_digest_on_the_direct_bus(tmp_path, plant, law):
    golden = GOLDEN_DIR / f"{plant}-{law}" / "metrics.json"
    if not golden.exists():
        pytest.skip(f"no golden trace for {plant}/{law}")
    from canrig.tools.run import session
    from canrig.tools.run.config import resolve

    out = session.run(
        resolve(None, {"plant": plant, "law": law, "duration_s": GOLDEN_DURATION_S, "bus": "direct"}),
        tmp_path,
        options=NO_PLOT,
    )
    assert out.metrics["bus"] == "direct"
    assert out.metrics["trace_digest"] == json.loads(golden.read_text())["trace_digest"]


def test_stamps_like_virtual_unless_asked_not_to(ch):
    a, b = can.Bus(interface=INTERFACE, channel=ch), can.Bus(interface=INTERFACE, channel=ch)
    keep = can.Bus(interface=INTERFACE, channel=ch, preserve_timestamps=True)
    try:
        t0 = time.time()
        m = _msg()
        a.send(m)
        got = b.recv(0.0)
        assert got is m and t0 <= got.timestamp <= time.time()
        k = can.Message(arbitration_id=0x1, data=b"", is_extended_id=False, timestamp=12.5)
        keep.send(k)
        assert b.recv(0.0).timestamp == 12.5
    finally:
        for bus in (a, b, keep):
            bus.shutdown()
