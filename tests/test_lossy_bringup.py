"""A bring-up that survives a lossy bus: a lost SDO answer, boot-up or statusword is asked for again.

In lockstep the in-process drive is serviced while the controller waits, so a lost answer is known
at once and the retry costs no wall-clock time: the trace of a lossy start is the same on every run.
``canrig run --fault drop=0.01`` refused to start for seeds 2, 4 and 7 before the retries ("No SDO
response received"); it starts now.
"""

from __future__ import annotations

import json

import pytest

from canrig.tools.cli.main import main


def _run(tmp_path, name, *args):
    out = tmp_path / name
    code = main(["run", "--no-plot", "--duration", "0.3", "--out", str(out), "--quiet", *args])
    metrics = json.loads((out / "metrics.json").read_text())
    return code, metrics, (out / "trace.log").read_text().splitlines()


def _requests(trace, data_prefix: str) -> int:
    """SDO requests to node 1 whose data start with *data_prefix* (candump hex)."""
    return sum(1 for line in trace if line.split()[2].startswith(f"601#{data_prefix}"))


def test_a_lost_sdo_answer_is_asked_again_and_the_trace_is_the_same_every_run(tmp_path, monkeypatch):
    from canrig.rig_sim import node as rig_node

    real = rig_node.RigNode.handle
    lost: list[int] = []

    def lossy(self, msg):  # the drive's first answer to the write of 0x6076 is lost on the bus
        out = real(self, msg)
        if msg.arbitration_id == 0x601 and msg.data[0] == 0x23 and msg.data[1:3] == b"\x76\x60" and len(lost) < 1:
            lost.append(1)
            return []
        return out

    monkeypatch.setattr(rig_node.RigNode, "handle", lossy)
    code, metrics, trace = _run(tmp_path, "a")
    assert code == 0 and metrics["completed"] is True
    assert _requests(trace, "23766000") == 2  # the expedited write of 0x6076:00, sent twice
    lost.clear()
    again = _run(tmp_path, "b")
    assert again[1]["trace_digest"] == metrics["trace_digest"]


def test_a_lost_boot_up_and_a_lost_statusword_are_asked_for_again(tmp_path, monkeypatch):
    from canrig.rig_sim import node as rig_node

    real_boot, real_handle = rig_node.RigNode.boot, rig_node.RigNode.handle
    booted: list[int] = []

    def silent_first_boot(self):  # the first boot-up message is lost
        out = real_boot(self)
        booted.append(1)
        return out if len(booted) > 1 else []

    def no_status_on_start(self, msg):  # the statusword PDO sent on entering OPERATIONAL is lost
        out = real_handle(self, msg)
        if msg.arbitration_id == 0 and msg.data[0] == 1 and msg.data[1] == 0:
            return []
        return out

    monkeypatch.setattr(rig_node.RigNode, "boot", silent_first_boot)
    monkeypatch.setattr(rig_node.RigNode, "handle", no_status_on_start)
    code, metrics, trace = _run(tmp_path, "a")
    assert code == 0 and metrics["completed"] is True
    ids = [line.split()[2] for line in trace]
    assert "000#8201" in ids  # NMT reset communication of node 1: it announced itself again
    assert "000#0101" in ids  # NMT start of node 1 again, after the broadcast start went unanswered
    assert _requests(trace, "40416000") >= 1  # and its statusword read over SDO


@pytest.mark.parametrize("seed", [2, 7])
def test_one_percent_loss_starts(tmp_path, seed):
    code, metrics, _ = _run(tmp_path, "a", "--fault", "drop=0.01", "--seed", str(seed))
    assert metrics["ticks"] > 0, f"seed {seed}: the run did not start"
    assert code == 0, f"seed {seed}: exit {code}"
