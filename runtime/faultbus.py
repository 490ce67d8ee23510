"""Seeded, reproducible fault injection on one node's transmit side, as a CAN disturber would.

:class:`FaultyBus` wraps a real python-can bus; frames that node sends pass through the injector,
frames it receives pass untouched. Wrap the rig's connection to disturb what the controller
hears, the controller's to disturb what the drives hear. Every injected fault is counted
(:attr:`FaultyBus.injected`), so a run can reconcile frames lost against frames counted.

Spec syntax (``--fault``, repeatable), ``[SIDE:]KIND=ARGS[@MESSAGE]``:

========================  =====================================================================
``drop=P``                drop each frame with probability P
``burst=P:L``             with probability P per frame, drop that frame and the next L-1
                          (counted per frame; ``SIDE:bursts`` counts the bursts)
``delay=P:N``             hold a frame back and send it after the next N frames of this node
``duplicate=P``           send a frame twice
``reorder=P``             swap a frame with the next frame of this node
``corrupt=P``             flip one random data bit of a frame the E2E CRC protects (it then
                          fails its CRC on receipt); an unprotected frame (SYNC, NMT,
                          heartbeat) is lost instead, as CAN's own CRC-15 would discard it
``stuck=T0:DUR``          encoder frames repeat the counts sampled at T0 s for DUR s (valid
                          CRC and SYNC counter: a frozen encoder, not a broken frame)
``spike=T:COUNTS``        the encoder sample at T s is off by COUNTS counts (valid frame)
========================  =====================================================================

``SIDE`` is ``rig`` (default) or ``ctrl``; ``@MESSAGE`` limits a fault to one DBC message (e.g.
``drop=0.05@ENCODERS_1``). Time for ``stuck``/``spike`` is the tick of the encoder frame (its
count times the period). The RNG is seeded per side from the run's seed.
"""

from __future__ import annotations

import random
from collections import Counter
from dataclasses import dataclass
from typing import Any

import can

from canrig.dbc.codec import get_codec
from canrig.dbc.errors import ContractError
from canrig.dbc.message_codec import Value

__all__ = ["FAULT_KINDS", "SIDES", "FaultSpec", "FaultyBus", "parse_fault"]

FAULT_KINDS = ("drop", "burst", "delay", "duplicate", "reorder", "corrupt", "stuck", "spike")
SIDES = ("rig", "ctrl")
_ARITY = {"drop": 1, "burst": 2, "delay": 2, "duplicate": 1, "reorder": 1, "corrupt": 1, "stuck": 2, "spike": 2}
_ENCODER_PREFIXES = ("ENCODERS_", "JOINT_POSITION_")


@dataclass(frozen=True)
class FaultSpec:
    """One parsed ``--fault`` entry."""

    side: str
    kind: str
    args: tuple[float, ...]
    message: str | None = None

    def __str__(self) -> str:
        args = ":".join(f"{a:g}" for a in self.args)
        return f"{self.side}:{self.kind}={args}" + (f"@{self.message}" if self.message else "")


def parse_fault(text: str) -> FaultSpec:
    """Parse ``[SIDE:]KIND=ARGS[@MESSAGE]``.

    :raises ValueError: naming the bad part and what would be valid.
    """
    body = text.strip()
    side = "rig"
    head, sep, rest = body.partition("=")
    if not sep:
        raise ValueError(f"fault {text!r}: expected KIND=ARGS, e.g. drop=0.01 (kinds: {', '.join(FAULT_KINDS)})")
    if ":" in head:
        side, head = head.split(":", 1)
    if side not in SIDES:
        raise ValueError(f"fault {text!r}: side {side!r} must be one of {', '.join(SIDES)}")
    kind = head
    if kind not in FAULT_KINDS:
        raise ValueError(f"fault {text!r}: unknown kind {kind!r} (valid: {', '.join(FAULT_KINDS)})")
    message = None
    if "@" in rest:
        rest, message = rest.split("@", 1)
        if message not in get_codec().by_name:
            raise ValueError(f"fault {text!r}: no DBC message named {message!r}")
    try:
        args = tuple(float(a) for a in rest.split(":"))
    except ValueError:
        raise ValueError(f"fault {text!r}: arguments {rest!r} must be numbers") from None
    if len(args) != _ARITY[kind]:
        form = {1: "P", 2: {"burst": "P:L", "delay": "P:N", "stuck": "T0:DUR", "spike": "T:COUNTS"}.get(kind)}
        raise ValueError(f"fault {text!r}: {kind} takes {form[_ARITY[kind]]}")
    if kind in ("drop", "burst", "delay", "duplicate", "reorder", "corrupt") and not 0.0 <= args[0] <= 1.0:
        raise ValueError(f"fault {text!r}: probability {args[0]:g} must be in [0, 1]")
    if kind in ("burst", "delay") and (args[1] < 1 or args[1] != int(args[1])):
        raise ValueError(
            f"fault {text!r}: {'length' if kind == 'burst' else 'frames'} {args[1]:g} must be an integer >= 1"
        )
    if kind == "stuck" and (args[0] < 0 or args[1] <= 0):
        raise ValueError(f"fault {text!r}: stuck needs T0 >= 0 and DUR > 0")
    if kind in ("stuck", "spike") and side != "rig":
        raise ValueError(f"fault {text!r}: {kind} is an encoder fault: it applies to the rig side only")
    return FaultSpec(side, kind, args, message)


class FaultyBus(can.BusABC):
    """A python-can bus whose transmitted frames pass through fault injectors.

    :param inner: the real bus.
    :param faults: specs for this side (others are ignored).
    :param seed: RNG seed.
    :param period_s: control period, the time base of ``stuck``/``spike``.
    """

    def __init__(self, inner: can.BusABC, faults: list[FaultSpec], seed: int, period_s: float) -> None:
        self.inner = inner
        self.faults = list(faults)
        self.rng = random.Random(seed)
        self.period_s = period_s
        self.injected: Counter[str] = Counter()
        self._codec = get_codec()
        self._held: list[list[Any]] = []  # [frames_to_wait, msg]
        self._swap: can.Message | None = None
        self._burst_left = 0
        self._burst: FaultSpec | None = None
        self._encoder_ticks: Counter[int] = Counter()
        self._stuck_values: dict[int, tuple[Value, ...]] = {}
        super().__init__(channel=getattr(inner, "channel_info", "faulty"))
        self.channel_info = f"fault injection over {getattr(inner, 'channel_info', inner)}"

    # -- python-can plumbing --------------------------------------------------------------------
    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return self.inner.recv(timeout), False

    def fileno(self) -> int:
        return self.inner.fileno()

    def discard_held(self) -> int:
        """Forget the frames the injectors hold (delayed, or waiting for a swap) without sending
        them: a replay ending where its recorded run ended, which never delivered them either.

        :returns: how many frames were dropped.
        """
        n = len(self._held) + (self._swap is not None)
        self._held.clear()
        self._swap = None
        return n

    def shutdown(self) -> None:
        for _wait, msg in self._held:  # nothing is silently lost: held frames still go out
            self.inner.send(msg)
        self._held.clear()
        if self._swap is not None:
            self.inner.send(self._swap)
            self._swap = None
        super().shutdown()
        self.inner.shutdown()

    # -- injection ------------------------------------------------------------------------------
    def _applies(self, f: FaultSpec, name: str) -> bool:
        return f.message is None or f.message == name

    def _count(self, f: FaultSpec) -> None:
        self.injected[f"{f.side}:{f.kind}"] += 1

    def _encoder_fault(self, msg: can.Message, name: str) -> can.Message:
        mc = self._codec.by_name[name]
        tick = self._encoder_ticks[msg.arbitration_id]
        self._encoder_ticks[msg.arbitration_id] += 1
        t = tick * self.period_s
        values: tuple[Value, ...] | None = None
        for f in self.faults:
            if f.kind not in ("stuck", "spike") or not self._applies(f, name):
                continue
            try:
                values = values or mc.decode(msg.data)
            except ValueError:
                return msg
            if f.kind == "stuck":
                t0, dur = f.args
                if t0 - 0.5 * self.period_s <= t < t0 + dur:
                    frozen = self._stuck_values.setdefault(msg.arbitration_id, values[:-1])
                    values = (*frozen, values[-1])
                    self._count(f)
            elif abs(t - f.args[0]) < 0.5 * self.period_s:
                sig = mc.signals[0]
                lo, hi = self._signal_range(name, sig)
                span = hi - lo + 1
                v = (int(values[0]) + int(f.args[1]) - lo) % span + lo
                values = (v, *values[1:])
                self._count(f)
        if values is None:
            return msg
        return can.Message(arbitration_id=msg.arbitration_id, data=mc.encode(values), is_extended_id=False)

    def _protected(self, msg: can.Message) -> bool:
        mc = self._codec.by_id.get(msg.arbitration_id)
        return mc is not None and mc.protected and len(msg.data) == mc.length

    def _signal_range(self, name: str, signal: str) -> tuple[int, int]:
        from canrig.dbc import message

        s = message(name).get_signal_by_name(signal)
        if s.minimum is None or s.maximum is None:
            raise ContractError(f"{name}.{signal} has no range in the DBC")
        return int(s.minimum), int(s.maximum)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        name = self._codec.by_id[msg.arbitration_id].name if msg.arbitration_id in self._codec.by_id else ""
        if name.startswith(_ENCODER_PREFIXES):
            msg = self._encoder_fault(msg, name)
        out: list[can.Message] = []
        dropped = False
        burst = self._burst
        if self._burst_left > 0 and burst is not None and self._applies(burst, name):
            self._burst_left -= 1
            dropped = True
            self._count(burst)
        rng = self.rng
        for f in self.faults:
            if dropped or f.kind in ("stuck", "spike") or not self._applies(f, name):
                continue
            p = f.args[0]
            if rng.random() >= p:
                continue
            self._count(f)
            if f.kind == "drop":
                dropped = True
            elif f.kind == "burst":  # counted per frame dropped; bursts started under "<side>:bursts"
                dropped = True
                self._burst, self._burst_left = f, int(f.args[1]) - 1
                self.injected[f"{f.side}:bursts"] += 1
            elif f.kind == "corrupt" and not self._protected(msg):
                dropped = True  # the bus's CRC-15 catches it: the frame never arrives
            elif f.kind == "corrupt":
                data = bytearray(msg.data)
                bit = rng.randrange(8 * len(data))
                data[bit // 8] ^= 1 << (bit % 8)
                msg = can.Message(arbitration_id=msg.arbitration_id, data=bytes(data), is_extended_id=False)
            elif f.kind == "duplicate":
                out.append(msg)
            elif f.kind == "delay":
                self._held.append([int(f.args[1]), msg])
                dropped = True
            elif f.kind == "reorder" and self._swap is None:
                self._swap = msg
                dropped = True
        if not dropped:
            out.insert(0, msg)
            if self._swap is not None and self._swap is not msg:
                out.append(self._swap)
                self._swap = None
        # frames held back by `delay` go out after N further frames of this node
        for entry in list(self._held):
            if entry[1] is msg:
                continue
            entry[0] -= 1
            if entry[0] <= 0:
                out.append(entry[1])
                self._held.remove(entry)
        for m in out:
            self.inner.send(m, timeout)
