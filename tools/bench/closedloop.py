"""Bench (a), (b), (c): the bus, the closed loop and the firmware step, timed side by side.

- (a) ``raw_bus``: exactly one tick's cyclic frames of a plant (from the DBC schedule: SYNC, the
  feedback frames, the commands) sent and received over two python-can ``virtual`` connections,
  prebuilt: no codec, no physics. Ticks per second.
- (b) ``lockstep``: the real thing, :class:`firmware_py.loop.LockstepLoop` against the in-process
  rig with the trace recorder writing a candump file, for ``sea``/``rise-fir`` and ``arm2``/``atan``.
  Ticks per second, and a per-tick breakdown into bus (= (a)), codec (encode and decode of that
  tick's frames), firmware step, physics and the rest (loop, rig node, trace, counters).
- (c) ``firmware``: the firmware step (estimate -> plan -> law -> limit, ``App.tick``) of every
  law on a recorded feedback sequence. Microseconds per tick.

Each figure is the best of several repeats (the least disturbed on a shared machine).
"""

from __future__ import annotations

import tempfile
import time
import uuid
from pathlib import Path
from typing import Any

import can

from dbc.canopen import NMT, Controlword
from dbc.codec import get_codec
from dbc.e2e import sync_counter
from dbc.schedule import cyclic_schedule
from firmware_py.apps import APPS, laws_for
from firmware_py.config import build_app
from firmware_py.decode import FeedbackFrames
from firmware_py.encode import CommandFrames
from firmware_py.loop import LockstepLoop
from rig_sim.integrate import integrate
from rig_sim.node import RigNode
from rig_sim.service import RigService
from tools.bench.report import grid
from tools.recorder import TraceRecorder
from tools.runconfig import resolve

__all__ = ["PAIRS", "measure", "to_json", "table"]

#: The closed loops of (a) and (b): JSON key -> (plant, law).
PAIRS = {"sea_rise_fir": ("sea", "rise-fir"), "arm2_atan": ("arm2", "atan")}


def _best(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        best = min(best, fn())
    return best


def _valid_values(mc: Any) -> tuple:
    """A value inside every signal's range (its minimum, or 0 if that is allowed)."""
    from dbc import message

    msg = message(mc.name)
    out = []
    for name in mc.signals:
        sig = msg.get_signal_by_name(name)
        lo = sig.minimum if sig.minimum is not None else 0
        hi = sig.maximum if sig.maximum is not None else 0
        out.append(0 if lo <= 0 <= hi else lo)
    return tuple(out)


def _raw_bus_tick_s(plant: str, ticks: int) -> float:
    """Seconds per tick to move one tick's cyclic frames, prebuilt, over the virtual bus."""
    codec = get_codec()
    every = [m for m in cyclic_schedule(plant) if m.every_syncs == 1]
    frames = []
    for m in every:
        mc = codec[m.name]
        values = _valid_values(mc)
        frames.append((m.sender == "CONTROLLER", m.name == "SYNC",
                       can.Message(arbitration_id=mc.frame_id, data=mc.encode(values), is_extended_id=False)))
    sync = [f for _tx, s, f in frames if s]
    fb = [f for tx, _s, f in frames if not tx]
    cmd = [f for tx, s, f in frames if tx and not s]
    ch = f"bench-{uuid.uuid4().hex[:8]}"
    ctrl, rig = can.Bus(interface="virtual", channel=ch), can.Bus(interface="virtual", channel=ch)
    try:
        t0 = time.perf_counter()
        for _ in range(ticks):
            for m in sync:
                ctrl.send(m)
                rig.recv(0.0)
            for m in fb:
                rig.send(m)
                ctrl.recv(0.0)
            for m in cmd:
                ctrl.send(m)
                rig.recv(0.0)
        return (time.perf_counter() - t0) / ticks
    finally:
        ctrl.shutdown()
        rig.shutdown()


def _lockstep_tick_s(plant: str, law: str, ticks: int, generic_physics: bool = False) -> float:
    """Seconds per tick of a full lockstep run (start-up and shut-down excluded).

    :param generic_physics: integrate with the generic RK4 on ``plant.rhs`` at 10 sub-steps (what
        the rig did before the plants' unrolled RK4 and per-plant step), to measure what they buy.
    """
    r = resolve(None, {"plant": plant, "law": law, "duration_s": ticks / 1000.0})
    ch = f"bench-{uuid.uuid4().hex[:8]}"
    ctrl, rig_bus = can.Bus(interface="virtual", channel=ch), can.Bus(interface="virtual", channel=ch)
    with tempfile.TemporaryDirectory() as tmp:
        rec = TraceRecorder(Path(tmp) / "trace.log", sim_period_s=r.run.period_s)
        try:
            app = build_app(r.controller)
            node = RigNode(r.rig)
            if generic_physics:
                node.advance, node.substeps = None, 10
            rig = RigService(rig_bus, node)
            rig.start()
            marks: dict[int, float] = {}
            loop = LockstepLoop(ctrl, app, rate_hz=r.run.rate_hz, ticks=r.run.ticks, params=r.controller.controller,
                                idle=rig.service, sink=rec, progress=lambda k, _n: marks.setdefault(k, time.perf_counter()),
                                progress_every=max(1, ticks // 10))
            res = loop.run()
        finally:
            rec.close()
            ctrl.shutdown()
            rig_bus.shutdown()
    if res.faulted or len(marks) < 2:
        raise RuntimeError(f"bench lockstep {plant}/{law} did not run cleanly: {res.faults}")
    ks = sorted(marks)
    return (marks[ks[-1]] - marks[ks[0]]) / (ks[-1] - ks[0])


def _enabled_node(plant: str, law: str) -> tuple[Any, RigNode, CommandFrames, FeedbackFrames, Any]:
    r = resolve(None, {"plant": plant, "law": law})
    app = build_app(r.controller)
    node = RigNode(r.rig)
    tx, rx = CommandFrames(app.node_ids), FeedbackFrames(app.node_ids)
    node.boot()
    node.handle(tx.nmt(NMT.start))
    for n in app.node_ids:
        for cw in (Controlword.shutdown, Controlword.switch_on, Controlword.enable_operation):
            node.handle(tx.controlword(n, int(cw), 0))
    return r, node, tx, rx, app


def _feedback_sequence(plant: str, law: str, ticks: int) -> list[dict[int, tuple]]:
    """The decoded feedback of a closed-loop run (rig and application, no bus)."""
    _r, node, tx, rx, app = _enabled_node(plant, law)
    seq = []
    for k in range(ticks):
        c = sync_counter(k)
        fb = {}
        for m in node.handle(tx.sync(c)):
            x = rx.parse(m)
            if x is not None and x.kind in ("encoders", "joint_position"):
                fb[x.node] = x.values
        seq.append(fb)
        torques, _row = app.tick(k, k / 1000.0, fb)
        for n, tau in zip(app.node_ids, torques):
            node.handle(tx.torque(n, tau, c))
    return seq


def _firmware_step_s(plant: str, law: str, seq: list[dict[int, tuple]]) -> float:
    r = resolve(None, {"plant": plant, "law": law})
    app = build_app(r.controller)
    tick = app.tick
    t0 = time.perf_counter()
    for k, fb in enumerate(seq):
        tick(k, k / 1000.0, fb)
    return (time.perf_counter() - t0) / len(seq)


def _codec_tick_s(plant: str, repeat: int) -> float:
    """Encode and decode of one tick's cyclic frames with canrig's codec."""
    codec = get_codec()
    mcs = [codec[m.name] for m in cyclic_schedule(plant) if m.every_syncs == 1]
    samples = [(mc, _valid_values(mc)) for mc in mcs]
    payloads = [(mc, mc.encode(v)) for mc, v in samples]

    def once() -> float:
        t0 = time.perf_counter()
        for _ in range(2000):
            for mc, v in samples:
                mc.encode(v)
            for mc, d in payloads:
                mc.decode(d)
        return (time.perf_counter() - t0) / 2000
    return _best(once, repeat)


def _physics_tick_s(plant: str, repeat: int) -> float:
    r, node, *_ = _enabled_node(plant, PAIRS_LAW[plant])
    plant_obj, x, n = node.plant, list(node.x), node.substeps
    u = [1.0] * len(plant_obj.node_ids)
    adv = getattr(plant_obj, "advance", None)

    def once() -> float:
        t0 = time.perf_counter()
        for _ in range(500):
            if adv is not None:
                adv(x, u, 0.001, n)
            else:
                integrate(plant_obj.rhs, 0.0, x, u, 0.001, n)
        return (time.perf_counter() - t0) / 500
    return _best(once, repeat)


PAIRS_LAW = {plant: law for plant, law in PAIRS.values()}


def measure(quick: bool = False) -> dict[str, Any]:
    """Run (a), (b), (c); returns seconds-per-tick figures and the firmware step per law."""
    repeat = 2 if quick else 5
    ticks = 1000 if quick else 3000
    out: dict[str, Any] = {"raw_bus": {}, "lockstep": {}, "breakdown": {}, "firmware": {}}
    seqs: dict[tuple[str, str], list] = {}
    for plant in APPS:
        for law in laws_for(plant):
            seqs[(plant, law)] = _feedback_sequence(plant, law, 600 if quick else 2000)
    for key, (plant, law) in PAIRS.items():
        raw = _best(lambda: _raw_bus_tick_s(plant, ticks), repeat)
        lock = _best(lambda: _lockstep_tick_s(plant, law, ticks), max(1, repeat // 2))
        fw = _best(lambda: _firmware_step_s(plant, law, seqs[(plant, law)]), repeat)
        codec_s = _codec_tick_s(plant, repeat)
        phys = _physics_tick_s(plant, repeat)
        out["raw_bus"][key] = raw
        out["lockstep"][key] = lock
        out["breakdown"][key] = {"bus": raw, "codec": codec_s, "firmware": fw, "physics": phys,
                                 "other": max(0.0, lock - raw - codec_s - fw - phys)}
    for (plant, law), seq in seqs.items():
        out["firmware"][law] = _best(lambda: _firmware_step_s(plant, law, seq), repeat)
    return out


def to_json(m: dict[str, Any]) -> dict[str, Any]:
    """``lockstep_ticks_per_s``, ``raw_bus_ticks_per_s`` (keys ``sea_rise_fir``, ``arm2_atan``),
    ``firmware_step_us`` (per law), ``lockstep_breakdown_us`` and ``lockstep_vs_raw_bus``."""
    return {
        "lockstep_ticks_per_s": {k: round(1 / v) for k, v in m["lockstep"].items()},
        "raw_bus_ticks_per_s": {k: round(1 / v) for k, v in m["raw_bus"].items()},
        "lockstep_vs_raw_bus": {k: round(m["lockstep"][k] / m["raw_bus"][k], 2) for k in m["lockstep"]},
        "firmware_step_us": {law: round(v * 1e6, 2) for law, v in m["firmware"].items()},
        "lockstep_breakdown_us": {k: {part: round(v * 1e6, 1) for part, v in b.items()}
                                  for k, b in m["breakdown"].items()},
    }


def table(m: dict[str, Any]) -> str:
    """(a) and (b) with the breakdown, then (c)."""
    body = []
    for key in PAIRS:
        b = m["breakdown"][key]
        body.append((key, f"{1 / m['raw_bus'][key]:.0f}", f"{1 / m['lockstep'][key]:.0f}",
                     f"{m['lockstep'][key] / m['raw_bus'][key]:.2f}",
                     *(f"{b[p] * 1e6:.1f}" for p in ("bus", "codec", "firmware", "physics", "other"))))
    a = grid("(a)+(b) lockstep closed loop vs the raw virtual bus (ticks/s; per-tick breakdown in us)",
             ("loop", "raw bus/s", "lockstep/s", "ratio", "bus", "codec", "firmware", "physics", "other"), body,
             foot="targets: sea_rise_fir >= 6000/s (aim 10000) and ratio <= 2; arm2_atan >= 3500/s", left=1)
    c = grid("(c) firmware step: estimate -> plan -> law -> limit (us per tick)", ("law", "us"),
             [(law, f"{v * 1e6:.2f}") for law, v in m["firmware"].items()],
             foot="targets: rise-fir <= 10 us, atan <= 15 us (two joints)", left=1)
    return a + "\n\n" + c
