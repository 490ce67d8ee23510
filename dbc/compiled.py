"""The compiled codec: an encoder and a decoder generated once per message from the DBC.

:func:`compile_message` reads a message's cantools definition (signal positions, byte order,
signedness, float-ness, conversion, DBC range), writes the Python source of two functions
specialised for that message and compiles them once, at load time. The source is kept on the
codec (:attr:`CompiledMessageCodec.source`) and shown in tracebacks. Two packing strategies:

``struct``
    every signal (the CRC byte aside) is little-endian, byte-aligned and 8, 16, 32 or 64 bits wide
    (or an IEEE float of 32 or 64 bits whose range float32 can hold): one :class:`struct.Struct`
    packs or unpacks them all in one C call.
``bits``
    anything else (a 24-bit field, odd bit offsets, big-endian "Motorola" signals): the payload is
    one Python ``int``, every signal a shift and a mask; signed fields are sign-extended with
    ``((u ^ s) - s)`` and raw values are checked against their bit width explicitly.

The conversions are cantools' own, written out (``cantools/database/conversion.py``):

- encode, integer signal: ``round(value)`` when scale is 1 and offset 0, else
  ``round((value - offset) / scale)`` -- Python's :func:`round`, half to even;
- encode, float signal: ``value``, or ``(value - offset) / scale``;
- decode: ``raw`` when scale is 1 and offset 0, else ``raw * scale + offset``;

with the very ``scale``/``offset`` objects cantools holds, so ints stay ints and floats round the
same way. A conversion of any other kind is called through cantools' own bound methods
(``numeric_scaled_to_raw``, ``raw_to_scaled``), and a layout neither strategy knows (a float of
another width; a multiplexed message, which no fixed tuple describes) is refused when the DBC is
loaded: a future DBC edit can slow the codec down or be refused, never make it disagree.
The tests prove both strategies bit-identical to cantools on every message (and on a synthetic
DBC full of awkward layouts), over the full signal ranges, in both directions.
"""

from __future__ import annotations

import linecache
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import cantools
from cantools.database.conversion import (
    BaseConversion,
    IdentityConversion,
    LinearConversion,
    NamedSignalConversion,
)

from canrig.dbc.e2e import CRC8_RESIDUE, crc8_continue, crc8_id_seed
from canrig.dbc.message_codec import MessageCodec, Value

__all__ = ["STRATEGIES", "CompiledMessageCodec", "SignalPlan", "compile_message"]

#: Packing strategies; ``auto`` picks ``struct`` where the layout allows, else ``bits``.
STRATEGIES = ("auto", "struct", "bits")

_INT_CODES = {8: "b", 16: "h", 32: "i", 64: "q"}
#: IEEE floats, as the DBC has them (``SIG_VALTYPE_`` 1 and 2).
_FLOAT_CODES = {32: "f", 64: "d"}
_FLT_MAX = struct.unpack("<f", b"\xff\xff\x7f\x7f")[0]


def _f32_bits(value: float, _pack: Callable[[float], bytes] = struct.Struct("<f").pack) -> int:  # noqa: B008 - the packer is bound once, at import
    """Bit pattern of *value* as a float32, overflowing to +-inf as cantools' C cast does."""
    try:
        return int.from_bytes(_pack(value), "little")
    except (OverflowError, struct.error):  # a float, or an int, past the largest float32
        as_double = float(value)  # an int beyond any double still raises OverflowError, as in cantools
        return 0x7F800000 if as_double > 0 else 0xFF800000


def _f64_bits(value: float, _pack: Callable[[float], bytes] = struct.Struct("<d").pack) -> int:  # noqa: B008 - the packer is bound once, at import
    """Bit pattern of *value* as a float64."""
    return int.from_bytes(_pack(value), "little")


def _f32_from(bits: int, _unpack: Callable[[bytes], tuple[float]] = struct.Struct("<f").unpack) -> float:  # noqa: B008 - the packer is bound once, at import
    """The float32 whose bit pattern is *bits*."""
    return _unpack(bits.to_bytes(4, "little"))[0]


def _f64_from(bits: int, _unpack: Callable[[bytes], tuple[float]] = struct.Struct("<d").unpack) -> float:  # noqa: B008 - the packer is bound once, at import
    """The float64 whose bit pattern is *bits*."""
    return _unpack(bits.to_bytes(8, "little"))[0]


#: One-byte ``bytes`` objects, indexed by value: the CRC byte without an allocation.
_BYTE = tuple(bytes((i,)) for i in range(256))


def _conversion_kind(conv: BaseConversion) -> str:
    """``identity`` or ``linear`` when we inline cantools' formula, else ``cantools``.

    A value table (:class:`NamedSignalConversion`) does not change the numbers: cantools builds
    the same plain conversion inside it, and so does this function (through the public factory).
    """
    if type(conv) is NamedSignalConversion:
        conv = BaseConversion.factory(scale=conv.scale, offset=conv.offset, choices=None, is_float=conv.is_float)
    if type(conv) is IdentityConversion:
        return "identity"
    if type(conv) is LinearConversion:
        return "linear"
    return "cantools"  # e.g. LinearIntegerConversion: its divmod trick is called, not copied


@dataclass(frozen=True)
class SignalPlan:
    """Layout and conversion of one signal, as read from cantools.

    :ivar index: position in the values tuple.
    :ivar start: cantools start bit (LSB for little-endian, MSB in sawtooth numbering for big-endian).
    :ivar kind: ``identity``, ``linear`` or ``cantools`` (see :func:`_conversion_kind`).
    """

    index: int
    name: str
    start: int
    length: int
    big_endian: bool
    signed: bool
    is_float: bool
    kind: str
    #: For a float32: whether its DBC range (or the lack of one) reaches past the largest float32,
    #: which cantools packs as +-inf and :mod:`struct` refuses: then only the bits path will do.
    may_overflow: bool = False

    @classmethod
    def of(cls, index: int, signal: cantools.database.can.Signal) -> SignalPlan:
        """The plan of cantools signal *signal*, number *index* in the tuple."""
        conv = signal.conversion
        overflow = False
        if conv.is_float and signal.length == 32:
            ends = [signal.minimum, signal.maximum]
            overflow = any(e is None or abs((e - conv.offset) / conv.scale) > _FLT_MAX for e in ends)
        return cls(
            index,
            signal.name,
            signal.start,
            signal.length,
            signal.byte_order == "big_endian",
            signal.is_signed,
            conv.is_float,
            _conversion_kind(conv),
            overflow,
        )

    @property
    def struct_code(self) -> str | None:
        """The :mod:`struct` code packing this signal on its own bytes, or ``None`` if none can."""
        if self.big_endian or self.start % 8:
            return None
        if self.is_float:
            return None if self.may_overflow else _FLOAT_CODES.get(self.length)
        code = _INT_CODES.get(self.length)
        return None if code is None else (code if self.signed else code.upper())

    def network_start(self) -> int:
        """Index of the signal's first bit in network order (bit 0 = MSB of byte 0), big-endian only."""
        return 8 * (self.start // 8) + (7 - self.start % 8)

    def shift(self, nbytes: int) -> int:
        """Shift of the signal's LSB in the payload as an int (little-endian int, or big-endian for BE)."""
        if self.big_endian:
            return 8 * nbytes - self.network_start() - self.length
        return self.start


class CompiledMessageCodec(MessageCodec):
    """One message, encoded and decoded by functions generated for it (see the module docstring).

    :param message: the cantools message definition (not multiplexed, not a container).
    :param strategy: ``auto``, ``struct`` or ``bits`` (:data:`STRATEGIES`).
    :raises ValueError: if *strategy* is ``struct`` and the layout does not allow it.
    """

    def __init__(self, message: cantools.database.can.Message, strategy: str = "auto") -> None:
        super().__init__(message)
        if strategy not in STRATEGIES:
            raise ValueError(f"strategy {strategy!r}: must be one of {', '.join(STRATEGIES)}")
        sigs = [message.get_signal_by_name(n) for n in self.signals]
        self.plans: tuple[SignalPlan, ...] = tuple(SignalPlan.of(i, s) for i, s in enumerate(sigs))
        for p in self.plans:
            if p.is_float and p.length not in _FLOAT_CODES:
                raise ValueError(f"{self.name}.{p.name}: {p.length}-bit floats are not supported")
        can_struct = all(p.struct_code for p in self.plans)
        if strategy == "struct" and not can_struct:
            raise ValueError(f"{self.name}: layout needs the bits strategy")
        self.backend = "struct" if strategy == "struct" or (strategy == "auto" and can_struct) else "bits"
        self._body = self.length - 1 if self.protected else self.length
        ns: dict[str, Any] = {
            "_self": self,
            "_BYTE": _BYTE,
            "_from_bytes": int.from_bytes,
            "_crc": crc8_continue,
            "_init": crc8_id_seed(self.frame_id),
            "_RESIDUE": CRC8_RESIDUE,
        }
        for p, s in zip(self.plans, sigs):
            i, conv = p.index, s.conversion
            ns[f"_lo{i}"], ns[f"_hi{i}"] = s.minimum, s.maximum
            ns[f"_sc{i}"], ns[f"_off{i}"] = conv.scale, conv.offset
            ns[f"_s2r{i}"], ns[f"_r2s{i}"] = conv.numeric_scaled_to_raw, conv.raw_to_scaled
        lines = [*self._encode_source(ns), "", *self._decode_source(ns)]
        #: The generated Python source of ``encode`` and ``decode``.
        self.source: str = "\n".join(lines) + "\n"
        filename = f"<canrig codec {self.name} ({self.backend})>"
        linecache.cache[filename] = (len(self.source), None, self.source.splitlines(True), filename)
        exec(compile(self.source, filename, "exec"), ns)
        self.encode: Callable[[Sequence[Value]], bytes] = ns["encode"]  # type: ignore[method-assign]  # generated per message
        self.decode: Callable[[bytes | bytearray], tuple[Value, ...]] = ns["decode"]  # type: ignore[method-assign]  # generated per message

    # the abstract methods are replaced per instance by the generated functions
    def encode(self, values: Sequence[Value]) -> bytes:  # pragma: no cover - replaced in __init__
        """See :meth:`MessageCodec.encode`."""
        raise NotImplementedError

    def decode(self, data: bytes | bytearray) -> tuple[Value, ...]:  # pragma: no cover - replaced
        """See :meth:`MessageCodec.decode`."""
        raise NotImplementedError

    # -- errors of the generated code -------------------------------------------------------
    def cannot_encode(self, values: Sequence[Value], exc: Exception) -> ValueError:
        """The error for values that pass the range check but still cannot be packed."""
        data: dict[str, Value] = dict(zip(self.signals, values))
        if self.protected:
            data["crc"] = 0
        return ValueError(f"{self.name}: cannot encode {data}: {exc}")

    def raw_error(self, values: Sequence[Value], index: int, raw: int) -> ValueError:
        """The error for a raw value that does not fit its bit field."""
        p = self.plans[index]
        return self.cannot_encode(
            values,
            OverflowError(
                f"{'signed' if p.signed else 'unsigned'} raw value {raw} of {p.name} does not fit in {p.length} bits"
            ),
        )

    # -- code generation --------------------------------------------------------------------
    def _raw_expr(self, p: SignalPlan) -> str:
        i = p.index
        if p.kind == "identity":
            return f"v{i}" if p.is_float else f"round(v{i})"
        if p.kind == "linear":
            return f"(v{i} - _off{i}) / _sc{i}" if p.is_float else f"round((v{i} - _off{i}) / _sc{i})"
        return f"_s2r{i}(v{i})"

    def _encode_source(self, ns: dict[str, Any]) -> list[str]:
        n = len(self.plans)
        src = ["def encode(values):", f"    if len(values) != {n}:", "        raise _self.count_error(values)"]
        if n:
            src.append(f"    {', '.join(f'v{i}' for i in range(n))}{',' if n == 1 else ''} = values")
        for p, (lo, hi) in zip(self.plans, self.ranges):
            conds = ([f"v{p.index} < _lo{p.index}"] if lo is not None else []) + (
                [f"v{p.index} > _hi{p.index}"] if hi is not None else []
            )
            if conds:
                src += [f"    if {' or '.join(conds)}:", f"        raise _self.range_error({p.index}, v{p.index})"]
        src.append("    try:")
        if self.backend == "struct":
            order = sorted(self.plans, key=lambda p: p.start)
            ns["_pack"] = struct.Struct(self._struct_format(order)).pack
            args = ", ".join(self._raw_expr(p) for p in order)
            src.append(f"        body = _pack({args})")
        else:
            src += [f"        r{p.index} = {self._raw_expr(p)}" for p in self.plans] or ["        pass"]
            ns["_f32_bits"], ns["_f64_bits"] = _f32_bits, _f64_bits
            src += [f"        r{p.index} = _f{p.length}_bits(r{p.index})" for p in self.plans if p.is_float]
        src += [
            "    except (ValueError, TypeError, OverflowError, _struct_error) as exc:",
            "        raise _self.cannot_encode(values, exc) from None",
        ]
        ns["_struct_error"] = struct.error
        if self.backend == "bits":
            src += self._bits_pack_source()
        if self.protected:
            src.append("    return body + _BYTE[_crc(body, _init)]")
        else:
            src.append("    return body")
        return src

    def _bits_pack_source(self) -> list[str]:
        src: list[str] = []
        parts: dict[bool, list[str]] = {False: [], True: []}
        for p in self.plans:
            i, mask = p.index, (1 << p.length) - 1
            if not p.is_float:
                lo, hi = (-(1 << (p.length - 1)), (1 << (p.length - 1)) - 1) if p.signed else (0, mask)
                src += [f"    if not {lo} <= r{i} <= {hi}:", f"        raise _self.raw_error(values, {i}, r{i})"]
            term = f"(r{i} & {mask:#x})" if p.signed and not p.is_float else f"r{i}"
            shift = p.shift(self._body)
            parts[p.big_endian].append(f"{term} << {shift}" if shift else term)
        le = " | ".join(parts[False]) or "0"
        be = " | ".join(parts[True])
        if not be:
            src.append(f"    body = ({le}).to_bytes({self._body}, 'little')")
        elif not parts[False]:
            src.append(f"    body = ({be}).to_bytes({self._body}, 'big')")
        else:
            src.append(
                f"    body = (({le}) | _from_bytes(({be}).to_bytes({self._body}, 'big'), 'little'))"
                f".to_bytes({self._body}, 'little')"
            )
        return src

    def _scaled_expr(self, p: SignalPlan, raw: str) -> str:
        i = p.index
        if p.kind == "identity":
            return raw
        if p.kind == "linear":
            return f"{raw} * _sc{i} + _off{i}"
        return f"_r2s{i}({raw}, False)"

    def _decode_source(self, ns: dict[str, Any]) -> list[str]:
        L = self.length
        src = ["def decode(data):", f"    if len(data) != {L}:", "        raise _self.dlc_error(data)"]
        if self.protected:
            # the CRC over the whole frame, CRC byte included, is the residue iff the byte is right
            src += ["    if _crc(data, _init) != _RESIDUE:", "        raise _self.crc_error()"]
        if self.backend == "struct":
            order = sorted(self.plans, key=lambda p: p.start)
            ns["_unpack_from"] = struct.Struct(self._struct_format(order)).unpack_from
            if [p.index for p in order] == list(range(len(order))) and all(p.kind == "identity" for p in order):
                src.append("    return _unpack_from(data)")
                return src
            src.append(
                f"    {', '.join(f'u{p.index}' for p in order)}{',' if len(order) == 1 else ''} = _unpack_from(data)"
            )
            exprs = [self._scaled_expr(p, f"u{p.index}") for p in self.plans]
        else:
            if any(not p.big_endian for p in self.plans):
                src.append("    x = _from_bytes(data, 'little')")
            if any(p.big_endian for p in self.plans):
                src.append("    xb = _from_bytes(data, 'big')")
            exprs = []
            for p in self.plans:
                mask, shift = (1 << p.length) - 1, p.shift(L)
                word = "xb" if p.big_endian else "x"
                raw = f"({word} >> {shift} & {mask:#x})" if shift else f"({word} & {mask:#x})"
                if p.is_float:
                    ns["_f32_from"], ns["_f64_from"] = _f32_from, _f64_from
                    raw = f"_f{p.length}_from{raw}"
                elif p.signed:
                    sign = 1 << (p.length - 1)
                    raw = f"(({raw} ^ {sign:#x}) - {sign:#x})"
                exprs.append(self._scaled_expr(p, raw))
        src.append(f"    return ({', '.join(exprs)}{',' if len(exprs) == 1 else ''})")
        return src

    def _struct_format(self, order: list[SignalPlan]) -> str:
        fmt, pos = "<", 0
        for p in order:
            gap = (p.start - pos) // 8
            fmt += "x" * gap + (p.struct_code or "")
            pos = p.start + p.length
        return fmt + "x" * ((8 * self._body - pos) // 8)


def compile_message(message: cantools.database.can.Message, strategy: str = "auto") -> CompiledMessageCodec:
    """Compile the codec of *message*.

    :param strategy: ``auto``, ``struct`` or ``bits`` (:data:`STRATEGIES`).
    :raises ContractError: for a multiplexed or container message.
    """
    return CompiledMessageCodec(message, strategy)
