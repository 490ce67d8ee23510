"""Bench (d): encode and decode of every message, cantools' codec against canrig's, side by side.

Both codecs do the same job through the same API (:mod:`canrig.dbc.codec`): range checks, conversion,
packing, CRC sealed on encode and checked on decode. ``cantools`` is the reference backend (cantools
does the packing), ``compiled`` the one both ends use, ``bits`` the compiled codec forced onto its
bit-level strategy (what an awkward future layout would get). Inputs are one fixed, mid-range
frame per message; the ratio is cantools' time over canrig's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from canrig.dbc.codec import get_codec
from canrig.dbc.message_codec import MessageCodec, Value
from canrig.tools.bench.report import grid
from canrig.tools.bench.timing import TimingPlan, best_per_call_ns

__all__ = ["CodecRow", "measure", "sample_values", "table", "to_json"]

_BACKENDS = ("cantools", "compiled", "bits")


@dataclass(frozen=True)
class CodecRow:
    """Time per call (us) of one message, per backend and direction."""

    name: str
    strategy: str
    encode_us: dict[str, float]
    decode_us: dict[str, float]

    @property
    def encode_speedup(self) -> float:
        """cantools encode time / compiled encode time."""
        return self.encode_us["cantools"] / self.encode_us["compiled"]

    @property
    def decode_speedup(self) -> float:
        """cantools decode time / compiled decode time."""
        return self.decode_us["cantools"] / self.decode_us["compiled"]


def sample_values(mc: MessageCodec) -> tuple[Value, ...]:
    """A representative frame: every signal at about 37 % of its range, on its raw grid."""
    out: list[Value] = []
    for name, (minimum, maximum) in zip(mc.signals, mc.ranges):
        sig = mc.message.get_signal_by_name(name)
        lo = 0 if minimum is None else minimum
        hi = (1 << min(sig.length, 16)) - 1 if maximum is None else maximum
        raw = round((lo + 0.37 * (hi - lo) - sig.offset) / sig.scale)
        value = raw * sig.scale + sig.offset
        out.append(int(value) if sig.scale == 1 and sig.offset == 0 else value)
    return tuple(out)


def measure(plan: TimingPlan) -> list[CodecRow]:
    """Time every message of the contract with every backend."""
    codecs = {b: get_codec(b) for b in _BACKENDS}
    rows = []
    for name, mc in codecs["compiled"].by_name.items():
        values = sample_values(mc)
        data = bytearray(codecs["cantools"][name].encode(values))  # python-can hands over a bytearray
        enc = best_per_call_ns({b: (codecs[b][name].encode, values) for b in _BACKENDS}, plan)
        dec = best_per_call_ns({b: (codecs[b][name].decode, data) for b in _BACKENDS}, plan)
        rows.append(
            CodecRow(name, mc.backend, {b: t / 1e3 for b, t in enc.items()}, {b: t / 1e3 for b, t in dec.items()})
        )
    return rows


def to_json(rows: list[CodecRow]) -> dict[str, Any]:
    """``codec_speedup`` (per message: cantools time / canrig time, per direction) and ``codec_us``."""
    return {
        "codec_speedup": {
            r.name: {"encode": round(r.encode_speedup, 2), "decode": round(r.decode_speedup, 2)} for r in rows
        },
        "codec_us": {
            r.name: {
                "strategy": r.strategy,
                **{b: {"encode": round(r.encode_us[b], 3), "decode": round(r.decode_us[b], 3)} for b in _BACKENDS},
            }
            for r in rows
        },
    }


def table(rows: list[CodecRow]) -> str:
    """The rows as a text table (times in microseconds per frame)."""
    head = (
        "message",
        "canrig",
        "enc cantools",
        "enc canrig",
        "enc bits",
        "x enc",
        "dec cantools",
        "dec canrig",
        "dec bits",
        "x dec",
    )
    body = [
        (
            r.name,
            r.strategy,
            *(f"{r.encode_us[b]:.2f}" for b in _BACKENDS),
            f"{r.encode_speedup:.1f}",
            *(f"{r.decode_us[b]:.2f}" for b in _BACKENDS),
            f"{r.decode_speedup:.1f}",
        )
        for r in rows
    ]
    worst_enc = min(rows, key=lambda r: r.encode_speedup)
    worst_dec = min(rows, key=lambda r: r.decode_speedup)
    foot = (
        f"slowest speed-up: encode {worst_enc.encode_speedup:.1f}x ({worst_enc.name}), "
        f"decode {worst_dec.decode_speedup:.1f}x ({worst_dec.name}); target >= 5x"
    )
    return grid("codec: us per frame (best of N), cantools vs canrig's compiled codec", head, body, foot)
