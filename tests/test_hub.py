"""canrig's bus hub: python-can-remote's clients meet on it as on python-can-remote's own server
(binary and JSON protocols, extended ids, no echo, a plain GET refused), runs over it give the
lockstep trace, its hops are marked, and python-can-remote's server stays selectable."""

from __future__ import annotations

import http.client
import json
import subprocess
import sys

import can
import pytest
from can_remote.client import RemoteClientProtocol
from can_remote.websocket import WebSocket
from helpers import NO_PLOT

from canrig.runtime.hops import read_hops
from canrig.tools.cli.main import main
from canrig.tools.run import session
from canrig.tools.run.config import resolve


@pytest.fixture
def hub(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-m", "canrig.tools.bus.server", "--relay", "hub", "--hops", str(tmp_path / "h.bin")],
        stdout=subprocess.PIPE,
        text=True,
    )
    url = proc.stdout.readline().strip()
    yield url, tmp_path / "h.bin"
    proc.terminate()
    assert proc.wait(10) == 0


def test_clients_meet_as_on_python_can_remote(hub):
    url, _ = hub
    a, b, c = (can.Bus(interface="remote", channel=url) for _ in range(3))
    try:
        sent = [
            can.Message(arbitration_id=0x201, data=b"\x01\x02\x03\x04", is_extended_id=False),
            can.Message(arbitration_id=0x1ABCDEF, data=bytes(8), is_extended_id=True),
            can.Message(arbitration_id=0x181, is_remote_frame=True, dlc=3, is_extended_id=False),
        ]
        for m in sent:
            a.send(m)
        for bus in (b, c):
            got = [bus.recv(2.0) for _ in sent]
            assert [(g.arbitration_id, g.is_extended_id, g.is_remote_frame, g.dlc, bytes(g.data)) for g in got] == [
                (m.arbitration_id, m.is_extended_id, m.is_remote_frame, m.dlc, bytes(m.data)) for m in sent
            ]
        assert a.recv(0.2) is None  # no echo to the sender
        assert "canrig bus hub" in a.channel_info
    finally:
        for bus in (a, b, c):
            bus.shutdown()


def test_json_protocol_clients_too(hub):
    url, _ = hub
    binary = can.Bus(interface="remote", channel=url)
    text = RemoteClientProtocol({}, WebSocket(url, ["can.json.v1"]))
    try:
        assert not text._use_binary
        text.send_msg(can.Message(arbitration_id=0x123, data=b"\xaa", is_extended_id=False))
        got = binary.recv(2.0)
        assert got is not None and got.arbitration_id == 0x123 and bytes(got.data) == b"\xaa"
        binary.send(can.Message(arbitration_id=0x124, data=b"\xbb\xcc", is_extended_id=False))
        back = text.recv(2.0)
        assert isinstance(back, can.Message) and back.arbitration_id == 0x124 and bytes(back.data) == b"\xbb\xcc"
    finally:
        binary.shutdown()
        text.close()


def test_a_plain_get_is_refused(hub):
    url, _ = hub
    host, port = url.removeprefix("ws://").rstrip("/").split(":")
    conn = http.client.HTTPConnection(host, int(port), timeout=5)
    conn.request("GET", "/")
    assert conn.getresponse().status == 404


@pytest.mark.parametrize("relay", ["hub", "can-remote"])
def test_lockstep_over_either_relay_gives_the_direct_trace(tmp_path, relay):
    direct = session.run(resolve(None, {"duration_s": 0.3}), tmp_path / "direct", options=NO_PLOT)
    remote = session.run(
        resolve(None, {"duration_s": 0.3, "bus": "remote", "rig": "process"}),
        tmp_path / relay,
        options=session.RunOptions(relay=relay, plot=False),
    )
    assert direct.exit_code == remote.exit_code == 0
    assert direct.metrics["trace_digest"] == remote.metrics["trace_digest"]


def test_canrig_hops_marks_every_process(tmp_path, capsys):
    code = main(["hops", "--duration", "0.6", "--rate", "200", "--out", str(tmp_path)])
    text = capsys.readouterr().out
    assert code in (0, 1)  # a loaded machine may fault the run; the marks are written either way
    doc = json.loads((tmp_path / "hops.json").read_text())
    assert doc["processes"] == ["controller", "hub", "rig"]
    assert {r["hop"] for r in doc["hops"]} >= {"SYNC: hub relays", "rig: decode + physics", "feedback: hub relays"}
    assert all(r["n"] > 0 for r in doc["hops"] + doc["totals"])
    assert "round trip: SYNC sent -> feedback decoded" in text
    process, marks = read_hops(tmp_path / "hops-rig.bin")
    assert process == "rig" and set(marks) == {"sync_in", "physics_done", "frames_built", "fb_sent"}
