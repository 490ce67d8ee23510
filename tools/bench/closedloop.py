"""Bench (a), (b), (c): the bus, the closed loop and the firmware step, timed side by side.

- (a) ``raw_bus``: exactly one tick's cyclic frames of a plant (from the DBC schedule: SYNC, the
  feedback frames, the commands) sent and received over two python-can ``virtual`` connections,
  prebuilt: no codec, no physics. Ticks per second. The same over canrig's ``direct`` bus, for
  reference.
- (b) ``lockstep``: the real thing, :class:`canrig.firmware_py.loop.LockstepLoop` against the in-process
  rig with the trace recorder writing a candump file (through its writer process where there is a
  spare CPU, :func:`canrig.tools.bench.lockstep.spare_cpu`, so that the figures compare with the
  earlier ones; ``direct, trace in-process`` is what ``canrig run`` does by default) and the
  samples streaming to disk, for
  ``sea``/``rise-fir`` and ``arm2``/``atan``, on the ``direct`` bus (the default) and on python-can's
  ``virtual`` bus; the ratio to (a) on ``virtual`` is the target. Per-tick breakdown into bus (=
  (a)), codec (encode and decode of that tick's frames), firmware step, physics and the rest (loop,
  rig node, trace, counters); the recorder's own cost is the same run without the recorder. The
  runs on the two buses must give the same ``trace_digest`` (the digest check).
- (c) ``firmware``: the firmware step (estimate -> plan -> law -> limit, ``App.tick``) of every
  law on a recorded feedback sequence. Microseconds per tick.

Each figure is the best of several repeats, contenders taken round-robin (the least disturbed
on a shared machine), on two clocks: wall time (``time.perf_counter``, ticks per second) and the
thread's CPU time (``time.thread_time``: what the loop itself cost, without the time other
processes held the core). Ratios are given on both.
"""

from __future__ import annotations

import time
from typing import Any

import can

from canrig.dbc.canopen import NMT, Controlword
from canrig.dbc.codec import get_codec
from canrig.dbc.e2e import sync_counter
from canrig.dbc.schedule import cyclic_schedule
from canrig.firmware_py.apps import APPS
from canrig.firmware_py.config import build_app
from canrig.firmware_py.decode import FeedbackFrames
from canrig.firmware_py.encode import CommandFrames
from canrig.firmware_py.laws.registry import laws_for
from canrig.rig_sim.integrate import integrate
from canrig.rig_sim.node import RigNode
from canrig.rig_sim.objects import store_profile
from canrig.tools.bench.lockstep import PAIRS, _lockstep_run, _min, _now, _per
from canrig.tools.bench.recorder import TRACED, _paired_recorder, _recorder, _recorder_inside, _recorder_line
from canrig.tools.bench.report import grid
from canrig.tools.bus.specs import BusSpec
from canrig.tools.run.config import resolve

__all__ = ["LOCKSTEP", "PAIRS", "RATIO_TARGET", "digest_ok", "measure", "table", "to_json"]


def _best(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        best = min(best, fn())
    return best


def _valid_values(mc: Any) -> tuple:
    """A value inside every signal's range (its minimum, or 0 if that is allowed)."""
    from canrig.dbc import message

    msg = message(mc.name)
    out = []
    for name in mc.signals:
        sig = msg.get_signal_by_name(name)
        lo = sig.minimum if sig.minimum is not None else 0
        hi = sig.maximum if sig.maximum is not None else 0
        out.append(0 if lo <= 0 <= hi else lo)
    return tuple(out)


def _raw_bus_tick_s(plant: str, ticks: int, bus: str = "virtual") -> float:
    """Seconds per tick (wall) to move one tick's cyclic frames, prebuilt, over the virtual bus."""
    return _raw_bus(plant, ticks, bus)["wall"]


def _raw_bus(plant: str, ticks: int, bus: str = "virtual") -> dict[str, float]:
    """Seconds per tick, per clock, to move one tick's cyclic frames, prebuilt, over *bus*
    (``virtual``: python-can's; ``direct``: canrig's)."""
    codec = get_codec()
    every = [m for m in cyclic_schedule(plant) if m.every_syncs == 1]
    frames = []
    for m in every:
        mc = codec[m.name]
        values = _valid_values(mc)
        frames.append(
            (
                m.sender == "CONTROLLER",
                m.name == "SYNC",
                can.Message(arbitration_id=mc.frame_id, data=mc.encode(values), is_extended_id=False),
            )
        )
    sync = [f for _tx, s, f in frames if s]
    fb = [f for tx, _s, f in frames if not tx]
    cmd = [f for tx, s, f in frames if tx and not s]
    spec = BusSpec.direct() if bus == "direct" else BusSpec.virtual()
    ctrl, rig = spec.open(), spec.open()
    try:
        t0 = _now()
        for _ in range(ticks):
            for frame in sync:
                ctrl.send(frame)
                rig.recv(0.0)
            for frame in fb:
                rig.send(frame)
                ctrl.recv(0.0)
            for frame in cmd:
                ctrl.send(frame)
                rig.recv(0.0)
        return _per(t0, _now(), ticks)
    finally:
        ctrl.shutdown()
        rig.shutdown()


def _enabled_node(plant: str, law: str) -> tuple[Any, RigNode, CommandFrames, FeedbackFrames, Any]:
    r = resolve(None, {"plant": plant, "law": law})
    app = build_app(r.controller)
    node = RigNode(r.rig)
    store_profile(node)  # canrig's mapping, as its bring-up writes it (the drive powers on stock)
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
            if x is not None and x[0] in ("encoders", "joint_position"):
                fb[x[1]] = x[2]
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
    _r, node, *_ = _enabled_node(plant, PAIRS_LAW[plant])
    plant_obj, x, n = node.plant, list(node.x), node.substeps
    u = [1.0] * len(plant_obj.node_ids)
    adv = getattr(plant_obj, "advance", None)

    def once() -> float:
        t0 = time.perf_counter()
        for _ in range(500):
            if adv is not None:
                adv(x, u, 0.001, n)
            else:
                integrate(plant_obj.derivatives, 0.0, x, u, 0.001, n)
        return (time.perf_counter() - t0) / 500

    return _best(once, repeat)


PAIRS_LAW = {plant: law for plant, law in PAIRS.values()}


#: The lockstep variants of (b), measured round-robin: name -> (bus, trace).
LOCKSTEP = {
    "direct": ("direct", True),
    "direct, trace in-process": ("direct", "in-process"),
    "direct, no trace": ("direct", False),
    "virtual": ("virtual", True),
}
#: Targets (issue 14): lockstep on the default bus at most this many times the raw virtual bus.
RATIO_TARGET = {"sea_rise_fir": 2.0, "arm2_atan": 2.5}


def measure(quick: bool = False) -> dict[str, Any]:
    """Run (a), (b), (c); returns seconds-per-tick figures per clock, the digests and the firmware
    step per law."""
    repeat = 2 if quick else 7
    ticks = 1000 if quick else 3000
    out: dict[str, Any] = {"raw_bus": {}, "lockstep": {}, "breakdown": {}, "firmware": {}, "digest": {}}
    seqs: dict[tuple[str, str], list] = {}
    for plant in APPS:
        for law in laws_for(plant):
            seqs[(plant, law)] = _feedback_sequence(plant, law, 600 if quick else 2000)
    for key, (plant, law) in PAIRS.items():
        raw: dict[str, dict[str, float] | None] = {"virtual": None, "direct": None}
        lock: dict[str, dict[str, float] | None] = dict.fromkeys(LOCKSTEP)
        digests: dict[str, set[str]] = {"direct": set(), "virtual": set()}
        rounds: list[dict[str, dict[str, float]]] = []
        _lockstep_run(plant, law, 200, bus="direct")  # warm-up: imports, codecs, caches
        for _ in range(repeat):  # round-robin: a burst of load elsewhere hits every contender alike
            for bus in raw:
                raw[bus] = _min(raw[bus], _raw_bus(plant, ticks, bus))
            rounds.append({})
            for name, (bus, trace) in LOCKSTEP.items():
                process = False if trace == "in-process" else None
                per, digest = _lockstep_run(plant, law, ticks, bus=bus, trace=bool(trace), process=process)
                lock[name] = _min(lock[name], per)
                rounds[-1][name] = per
                if digest is not None:
                    digests[bus].add(digest)
        out.setdefault("recorder", {})[key] = _paired_recorder(rounds)
        fw = _best(lambda plant=plant, law=law: _firmware_step_s(plant, law, seqs[(plant, law)]), repeat)
        codec_s = _codec_tick_s(plant, repeat)
        phys = _physics_tick_s(plant, repeat)
        out["raw_bus"][key] = raw
        out["lockstep"][key] = lock
        out["digest"][key] = {bus: sorted(d) for bus, d in digests.items()}
        wall = lock["direct"]["wall"]  # type: ignore[index]
        bus_s = raw["virtual"]["wall"]  # type: ignore[index]
        out["breakdown"][key] = {
            "bus": bus_s,
            "codec": codec_s,
            "firmware": fw,
            "physics": phys,
            "other": max(0.0, wall - bus_s - codec_s - fw - phys),
        }
    for (plant, law), seq in seqs.items():
        out["firmware"][law] = _best(lambda plant=plant, law=law, seq=seq: _firmware_step_s(plant, law, seq), repeat)
    return out


def digest_ok(m: dict[str, Any], key: str) -> bool:
    """The lockstep runs on both buses gave one and the same ``trace_digest``."""
    d = m["digest"][key]
    return len(d["direct"]) == 1 and d["direct"] == d["virtual"]


def _ratio(m: dict[str, Any], key: str, name: str, clock: str) -> float:
    return m["lockstep"][key][name][clock] / m["raw_bus"][key]["virtual"][clock]


def to_json(m: dict[str, Any]) -> dict[str, Any]:
    """``lockstep_ticks_per_s``, ``raw_bus_ticks_per_s`` (keys ``sea_rise_fir``, ``arm2_atan``; the
    default ``direct`` bus for the loop, python-can's ``virtual`` for the raw bus),
    ``lockstep_vs_raw_bus`` (their ratio, wall clock; ``_cpu``: thread CPU time),
    ``firmware_step_us`` (per law), ``lockstep_breakdown_us``, and per bus
    ``lockstep_ticks_per_s_by_bus`` / ``raw_bus_ticks_per_s_by_bus``, the recorder's cost
    ``recorder_us_per_tick`` / ``recorder_pct_of_tick`` (CPU time) and ``digest_check``."""
    keys = list(m["lockstep"])
    return {
        "lockstep_ticks_per_s": {k: round(1 / m["lockstep"][k]["direct"]["wall"]) for k in keys},
        "raw_bus_ticks_per_s": {k: round(1 / m["raw_bus"][k]["virtual"]["wall"]) for k in keys},
        "lockstep_vs_raw_bus": {k: round(_ratio(m, k, "direct", "wall"), 2) for k in keys},
        "lockstep_vs_raw_bus_cpu": {k: round(_ratio(m, k, "direct", "cpu"), 2) for k in keys},
        "lockstep_virtual_vs_raw_bus": {k: round(_ratio(m, k, "virtual", "wall"), 2) for k in keys},
        "lockstep_ticks_per_s_by_bus": {
            k: {name: round(1 / v["wall"]) for name, v in m["lockstep"][k].items()} for k in keys
        },
        "raw_bus_ticks_per_s_by_bus": {
            k: {bus: round(1 / v["wall"]) for bus, v in m["raw_bus"][k].items()} for k in keys
        },
        "recorder_us_per_tick": {k: round(_recorder(m, k)[0] * 1e6, 2) for k in keys},
        "recorder_pct_of_tick": {k: round(_recorder(m, k)[1] * 100, 1) for k in keys},
        "recorder_in_process_us_per_tick": {
            k: round(_recorder(m, k, "direct, trace in-process")[0] * 1e6, 2) for k in keys
        },
        "recorder_in_process_pct_of_tick": {
            k: round(_recorder(m, k, "direct, trace in-process")[1] * 100, 1) for k in keys
        },
        "recorder_loop_thread_us_per_tick": {
            k: {n: round(_recorder_inside(m, k, n)[0] * 1e6, 2) for n in TRACED} for k in keys
        },
        "recorder_loop_thread_pct_of_tick": {
            k: {n: round(_recorder_inside(m, k, n)[1] * 100, 1) for n in TRACED} for k in keys
        },
        "trace_writer_cpu_us_per_tick": {
            k: round(m["lockstep"][k]["direct"]["writer_cpu"] * 1e6, 2)
            if "writer_cpu" in m["lockstep"][k]["direct"]
            else None
            for k in keys
        },
        "digest_check": {k: {"ok": digest_ok(m, k), **m["digest"][k]} for k in keys},
        "firmware_step_us": {law: round(v * 1e6, 2) for law, v in m["firmware"].items()},
        "lockstep_breakdown_us": {
            k: {part: round(v * 1e6, 1) for part, v in b.items()} for k, b in m["breakdown"].items()
        },
    }


def table(m: dict[str, Any]) -> str:
    """(a) and (b) on both buses with the ratios, the recorder and the digest check; the
    breakdown; then (c)."""
    body = []
    for key in PAIRS:
        raw, lk = m["raw_bus"][key], m["lockstep"][key]
        for name in LOCKSTEP:
            body.append(
                (
                    key,
                    name,
                    f"{1 / raw['virtual']['wall']:.0f}",
                    f"{1 / lk[name]['wall']:.0f}",
                    f"{lk[name]['cpu'] * 1e6:.1f}",
                    f"{_ratio(m, key, name, 'wall'):.2f}",
                    f"{_ratio(m, key, name, 'cpu'):.2f}",
                    f"{RATIO_TARGET[key]:.1f}" if name == "direct" else "",
                )
            )
    a = grid(
        "(a)+(b) lockstep closed loop vs the raw python-can virtual bus (ticks/s wall; us/tick thread CPU)",
        ("loop", "bus", "raw virtual/s", "lockstep/s", "cpu us", "ratio wall", "ratio cpu", "target"),
        body,
        foot="\n".join(
            [
                "raw bus, same frames prebuilt: "
                + "; ".join(
                    f"{key} virtual {1 / m['raw_bus'][key]['virtual']['wall']:.0f}/s, "
                    f"direct {1 / m['raw_bus'][key]['direct']['wall']:.0f}/s"
                    for key in PAIRS
                ),
                *(_recorder_line(m, name) for name in TRACED),
                "trace writer process (its CPU for the frames, start-up left out, on another core): "
                + "; ".join(
                    f"{key} {m['lockstep'][key]['direct']['writer_cpu'] * 1e6:.1f} us/tick"
                    if "writer_cpu" in m["lockstep"][key]["direct"]
                    else f"{key} none (one CPU: the recorder writes in-process)"
                    for key in PAIRS
                ),
                "digest check, direct vs virtual: "
                + "; ".join(
                    f"{key} {'identical' if digest_ok(m, key) else 'DIFFERENT'} "
                    f"({(m['digest'][key]['direct'] or ['-'])[0][:16]}...)"
                    for key in PAIRS
                ),
            ]
        ),
        left=2,
    )
    bd = grid(
        "per-tick breakdown of lockstep on direct (us, wall): bus = raw virtual, other = the rest",
        ("loop", "bus", "codec", "firmware", "physics", "other"),
        [
            (key, *(f"{m['breakdown'][key][p] * 1e6:.1f}" for p in ("bus", "codec", "firmware", "physics", "other")))
            for key in PAIRS
        ],
        left=1,
    )
    c = grid(
        "(c) firmware step: estimate -> plan -> law -> limit (us per tick)",
        ("law", "us"),
        [(law, f"{v * 1e6:.2f}") for law, v in m["firmware"].items()],
        foot="targets: rise-fir <= 10 us, atan <= 15 us (two joints)",
        left=1,
    )
    return a + "\n\n" + bd + "\n\n" + c
