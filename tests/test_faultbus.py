"""The fault-injection bus: spec parsing and each kind's effect on a real virtual bus."""

from __future__ import annotations

import can
import pytest

from canrig.dbc.codec import get_codec
from canrig.runtime.faultbus import FaultyBus, parse_fault

CODEC = get_codec()


def enc_frame(k: int, motor: int = 1000) -> can.Message:
    mc = CODEC["ENCODERS_1"]
    return can.Message(arbitration_id=mc.frame_id, data=mc.encode((motor + k, 0, k % 240 + 1)), is_extended_id=False)


@pytest.mark.parametrize(
    "text,error",
    [
        ("drp=1", "unknown kind 'drp'"),
        ("drop=2", "must be in [0, 1]"),
        ("burst=0.1", "burst takes P:L"),
        ("ctrl:stuck=1:1", "rig side only"),
        ("x:drop=0.1", "side 'x'"),
        ("drop", "expected KIND=ARGS"),
        ("drop=0.1@NOPE", "no DBC message named 'NOPE'"),
        ("burst=0.1:0", "integer >= 1"),
    ],
)
def test_bad_specs_name_the_problem(text, error):
    with pytest.raises(ValueError, match=error.replace("[", r"\[").replace("]", r"\]")):
        parse_fault(text)


def run_through(specs, frames, seed=0):
    ch = f"fb-{id(frames)}-{seed}"
    inner = can.Bus(interface="virtual", channel=ch)
    listener = can.Bus(interface="virtual", channel=ch)
    bus = FaultyBus(inner, [parse_fault(s) for s in specs], seed=seed, period_s=0.001)
    for f in frames:
        bus.send(f)
    bus.shutdown()
    out = []
    while (m := listener.recv(0.0)) is not None:
        out.append(m)
    listener.shutdown()
    return out, bus.injected


def test_drop_all_and_none():
    frames = [enc_frame(k) for k in range(50)]
    assert run_through(["drop=1"], frames)[0] == []
    out, inj = run_through(["drop=0"], frames)
    assert [bytes(m.data) for m in out] == [bytes(f.data) for f in frames] and not inj


def test_burst_drops_consecutive_frames():
    frames = [enc_frame(k) for k in range(20)]
    out, inj = run_through(["burst=1:5"], frames[:5] + frames[5:])
    assert inj["rig:burst"] == 20 and out == []


def test_corrupt_breaks_the_crc_of_protected_frames_and_loses_unprotected_ones():
    frames = [enc_frame(k) for k in range(30)]
    out, inj = run_through(["corrupt=1"], frames)
    assert inj["rig:corrupt"] == 30
    for m in out:
        with pytest.raises(ValueError):
            CODEC["ENCODERS_1"].decode(m.data)
    sync = can.Message(arbitration_id=0x080, data=b"\x01", is_extended_id=False)
    out, inj = run_through(["ctrl:corrupt=1"], [sync])
    assert out == [] and inj["ctrl:corrupt"] == 1


def test_duplicate_reorder_delay_keep_every_frame():
    frames = [enc_frame(k) for k in range(40)]
    for spec in ("duplicate=0.3", "reorder=0.3", "delay=0.3:2"):
        out, inj = run_through([spec], frames, seed=3)
        sent = [bytes(m.data) for m in out]
        assert set(sent) == {bytes(f.data) for f in frames}, spec  # nothing lost
        if spec.startswith("duplicate"):
            assert len(sent) == 40 + inj["rig:duplicate"]
        else:
            assert len(sent) == 40 and sent != [bytes(f.data) for f in frames]


def test_stuck_and_spike_keep_frames_valid():
    frames = [enc_frame(k) for k in range(20)]
    out, inj = run_through(["stuck=0.005:0.005"], frames)
    values = [CODEC["ENCODERS_1"].decode(m.data) for m in out]  # CRC still valid
    assert [v[0] for v in values[5:10]] == [1005] * 5 and values[10][0] == 1010
    assert [v[2] for v in values] == [k % 240 + 1 for k in range(20)]  # counters run on
    assert inj["rig:stuck"] == 5
    out, inj = run_through(["spike=0.003:-500"], frames)
    assert CODEC["ENCODERS_1"].decode(out[3].data)[0] == 1003 - 500 and inj["rig:spike"] == 1


def test_message_filter():
    sync = can.Message(arbitration_id=0x080, data=b"\x01", is_extended_id=False)
    out, _inj = run_through(["drop=1@ENCODERS_1"], [enc_frame(0), sync])
    assert [m.arbitration_id for m in out] == [0x080]


def test_seeded():
    frames = [enc_frame(k) for k in range(200)]
    a, _ = run_through(["drop=0.2"], frames, seed=5)
    b, _ = run_through(["drop=0.2"], frames, seed=5)
    c, _ = run_through(["drop=0.2"], frames, seed=6)
    assert [bytes(m.data) for m in a] == [bytes(m.data) for m in b] != [bytes(m.data) for m in c]


def test_discard_held_drops_what_shutdown_would_flush():
    """A replay ends where its recorded run ended: the frames a delay injector still holds were
    never delivered then, so :meth:`FaultyBus.discard_held` forgets them (shutdown alone sends them)."""
    frames = [enc_frame(k) for k in range(3)]
    ch = "fb-discard"
    inner, listener = can.Bus(interface="virtual", channel=ch), can.Bus(interface="virtual", channel=ch)
    bus = FaultyBus(inner, [parse_fault("delay=1:5")], seed=0, period_s=0.001)
    for f in frames:
        bus.send(f)  # each held until 5 more frames of this node: none out yet
    assert listener.recv(0.0) is None
    assert bus.discard_held() == 3
    bus.shutdown()
    assert listener.recv(0.0) is None and inner._is_shutdown
    listener.shutdown()
    out, _inj = run_through(["delay=1:5"], frames)  # without discarding: all three go out at shutdown
    assert [bytes(m.data) for m in out] == [bytes(f.data) for f in frames]
