"""Test helpers for replay: changed configurations, and an offline reference for "the right frame".

:func:`first_changed_command` says, without the replay machinery (no replay bus, no scheduler, no
loop), where a changed controller first commands something else than the recorded one: it walks a
controller's own trace tick by tick, feeds every tick's feedback that arrived before the tick's
command (a held tick has none there) into the recorded configuration's application and the
changed one's, and returns the first tick whose torque command bytes differ. Up to that frame
both controllers saw the same frames, so that is where a replay must diverge.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from canrig.dbc.codec import get_codec
from canrig.dbc.errors import FrameError
from canrig.firmware_py.config import build_app
from canrig.firmware_py.decode import FeedbackFrames
from canrig.firmware_py.encode import CommandFrames
from canrig.tools.run.config import resolve, write_config
from canrig.tools.trace.reader import read_trace

__all__ = ["changed_config", "first_changed_command"]


def changed_config(config: Path, dst: Path, table: str, key: str, factor: float) -> Path:
    """A copy of *config* with ``[controller.TABLE] KEY`` multiplied by *factor*."""
    doc = tomllib.loads(config.read_text())
    doc["controller"][table][key] *= factor
    path = dst / f"{table}-{key}-x{factor:g}.toml"
    dst.mkdir(parents=True, exist_ok=True)
    write_config(doc, path)
    return path


def first_changed_command(trace: Path, recorded_cfg: Path, changed_cfg: Path) -> tuple[int, bytes, bytes]:
    """``(tick, recorded bytes, changed bytes)`` of the first torque command that differs.

    :raises AssertionError: the recorded configuration does not reproduce a recorded command (the
        reference itself would be wrong), or no command differs.
    """
    ref, new = (resolve(c) for c in (recorded_cfg, changed_cfg))
    a, b = build_app(ref.controller), build_app(new.controller)
    nodes = a.node_ids
    rx, tx = FeedbackFrames(nodes), CommandFrames(nodes)
    codec = get_codec()
    sync, torque_ids = codec["SYNC"].frame_id, {codec[f"TORQUE_COMMAND_{n}"].frame_id for n in nodes}
    period = ref.run.period_s
    k, counter, fb, done = -1, 0, {}, True
    for f in read_trace(trace):
        msg = f.msg
        if msg.arbitration_id == sync:
            c = msg.data[0]
            k = 0 if k < 0 else k + ((c - counter) % 240 or 240)
            counter, fb, done = c, {}, False
            continue
        if k < 0 or done:
            continue
        if msg.arbitration_id in torque_ids:
            done = True  # the tick's command: fresh if its feedback came before it
            if len(fb) < len(nodes):
                continue
            try:
                ta, _ = a.tick(k, k * period, fb)
                tb, _ = b.tick(k, k * period, fb)
            except FrameError:
                continue
            node = nodes[0]
            got_a = bytes(tx.torque(node, ta[0], counter).data)
            assert got_a == bytes(msg.data), f"tick {k}: the reference does not reproduce the recorded command"
            got_b = bytes(tx.torque(node, tb[0], counter).data)
            if got_b != got_a:
                return k, got_a, got_b
            continue
        try:
            parsed = rx.parse(msg)
        except FrameError:
            continue
        if parsed is None:
            continue
        kind, node, values, _name, ctr = parsed
        if kind in ("encoders", "joint_position") and ctr == counter:
            fb.setdefault(node, values)
    raise AssertionError("no torque command differs")
