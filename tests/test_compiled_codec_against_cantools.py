"""``dbc.compiled`` against cantools: every message of the contract DBC, ``tests/data/layouts.dbc``
and the extra layouts below compiled inside the test (not the cached codec: mutmut forks its workers
after ``get_codec()`` has built it, so only a codec built in the test shows a mutant of the
generator), encoded and decoded with every strategy and compared with cantools, the independent
reference; plus bytes computed by hand for awkward Motorola layouts and the generator's own plans.
Written to kill the mutants ``make mutate`` found (docs/testing.md).
"""

from __future__ import annotations

import linecache
import math
from pathlib import Path

import cantools
import pytest
from cantools.database.conversion import BaseConversion
from codec_support import bitwise_crc8, same_value

from canrig.dbc import load_database
from canrig.dbc.cantools_codec import CantoolsMessageCodec
from canrig.dbc.compiled import CompiledMessageCodec, SignalPlan, compile_message
from canrig.dbc.errors import FrameError

# -- dbc.compiled: every message compiled in the test, against cantools ------------------------------------
LAYOUTS = Path(__file__).parent / "data" / "layouts.dbc"

#: Layouts neither DBC has: Motorola fields not starting on bit 7 of a byte (bit 8 among them), value
#: tables on a scaled and on a float signal, a range past the raw width, no signal at all, only a crc,
#: float32 ranges at and past the largest float32, unbounded 32-bit fields, a scaled 64-bit integer.
EXTRAS = """VERSION ""

NS_ :
\tVAL_
\tSIG_VALTYPE_

BS_:

BU_: A B

BO_ 400 ODD_BE: 3 A
 SG_ a : 5|3@0+ (1,0) [0|7] "" B
 SG_ b : 2|7@0- (1,0) [-64|63] "" B
 SG_ c : 11|12@0+ (0.5,0) [0|2047.5] "" B

BO_ 406 BE_LOW: 2 A
 SG_ hi : 7|8@0+ (1,0) [0|255] "" B
 SG_ mid : 15|7@0+ (1,0) [0|127] "" B
 SG_ lo : 8|1@0+ (1,0) [0|1] "" B

BO_ 401 FLOAT_CHOICE: 4 A
 SG_ fc : 0|32@1- (2,0) [-100|100] "" B

BO_ 402 SCALED_CHOICE: 1 A
 SG_ sc : 0|8@1+ (0.5,0) [0|127.5] "" B

BO_ 403 SEALED_WIDE: 2 A
 SG_ a : 0|8@1+ (1,0) [0|300] "" B
 SG_ crc : 8|8@1+ (1,0) [0|255] "" B

BO_ 404 EMPTY: 1 A

BO_ 405 CRC_ONLY: 1 A
 SG_ crc : 0|8@1+ (1,0) [0|255] "" B

BO_ 407 BIG_SCALED: 8 A
 SG_ n : 0|64@1+ (2,0) [0|36893488147419103230] "" B

BO_ 410 F_MAX: 4 A
 SG_ m : 0|32@1- (1,0) [-3.4028234663852886e+38|3.4028234663852886e+38] "" B

BO_ 411 F_SCALED: 4 A
 SG_ w : 0|32@1- (1e-10,0) [-1e+30|1e+30] "" B

BO_ 412 F_OFFSET: 4 A
 SG_ z : 0|32@1- (1,-3e+38) [0|3e+38] "" B

BO_ 413 F_OPEN: 4 A
 SG_ o : 0|32@1- (1,0) [0|0] "" B

BO_ 414 I32_OPEN: 4 A
 SG_ i : 0|32@1+ (1,0) [0|0] "" B

VAL_ 401 fc 0 "zero" ;
VAL_ 402 sc 0 "zero" ;
SIG_VALTYPE_ 401 fc : 1;
SIG_VALTYPE_ 410 m : 1;
SIG_VALTYPE_ 411 w : 1;
SIG_VALTYPE_ 412 z : 1;
SIG_VALTYPE_ 413 o : 1;
"""

DATABASES = {
    "canrig": load_database(),
    "layouts": cantools.database.load_file(str(LAYOUTS), database_format="dbc", strict=True),
    "extras": cantools.database.load_string(EXTRAS, database_format="dbc", strict=True),
}
MESSAGES = [(k, m.name) for k, db in DATABASES.items() for m in db.messages]
FLT_MAX = 3.4028234663852886e38  # (2 - 2^-23) * 2^127


def msg_of(key: str, name: str) -> cantools.database.can.Message:
    return DATABASES[key].get_message_by_name(name)


def _bounds(sig) -> tuple[float, float]:
    """The DBC range, or three raw steps past the raw bit range when it has none (integers)."""
    n = sig.length
    raw_lo, raw_hi = (-(1 << (n - 1)), (1 << (n - 1)) - 1) if sig.is_signed else (0, (1 << n) - 1)
    ends = sorted((raw_lo * sig.scale + sig.offset, raw_hi * sig.scale + sig.offset))
    lo = sig.minimum if sig.minimum is not None else ends[0] - 3 * abs(sig.scale)
    hi = sig.maximum if sig.maximum is not None else ends[1] + 3 * abs(sig.scale)
    return lo, hi


def candidates(sig) -> list:
    """Deterministic values of a signal: its ends, grid points, half steps, ints, zero."""
    if sig.conversion.is_float:
        if sig.minimum is None:  # unbounded: past the largest float32 too (cantools packs +-inf)
            return [0.0, 1.5, -2.25, 1e39, -1e39, 3.0e38, 7]
        lo, hi = sig.minimum, sig.maximum
        return [lo, hi, (lo + hi) / 2, 0.0 if lo <= 0 <= hi else hi / 3, 1.25 if lo <= 1.25 <= hi else lo, 3]
    lo, hi = _bounds(sig)
    sc, off = sig.scale, sig.offset
    r_lo, r_hi = sorted(((lo - off) / sc, (hi - off) / sc))
    r_lo, r_hi = math.ceil(r_lo), math.floor(r_hi)
    r_mid = (r_lo + r_hi) // 2
    out = [lo, hi, r_mid * sc + off, (r_mid + 0.5) * sc + off, (r_lo + 1) * sc + off, math.ceil(lo) + 1]
    out += [(r_lo + 2.5) * sc + off, (r_hi - 1) * sc + off]
    return [v for v in out if lo <= v <= hi] or [lo]


def value_tuples(sigs) -> list[tuple]:
    """Tuples mixing every signal's candidates (rotated, so neighbours differ)."""
    cands = [candidates(s) for s in sigs]
    count = max((len(c) for c in cands), default=1)
    return [tuple(c[(k + j) % len(c)] for j, c in enumerate(cands)) for k in range(count)]


def payloads(length: int, protected: bool, frame_id: int) -> list[bytes]:
    """Deterministic payloads, the CRC sealed by the bit-by-bit CRC when the message has one."""
    body = length - 1 if protected else length
    bodies = [
        bytes(body),
        b"\xff" * body,
        bytes((0x5A + 0x35 * i) & 0xFF for i in range(body)),
        bytes((0xA5 ^ (7 * i)) & 0xFF for i in range(body)),
        bytes(0x80 >> (i % 8) for i in range(body)),
        bytes(range(1, body + 1)),
        bytes((0x7F, 0x80, 0x01, 0xFE, 0x3C, 0xC3, 0x55, 0xAA)[:body]),
    ]
    return [b + bytes([bitwise_crc8(frame_id, b)]) if protected else b for b in bodies]


def outcome(fn, arg):
    try:
        return ("ok", fn(arg))
    except FrameError as exc:
        return ("rejected", exc.reason, exc.detail)
    except ValueError as exc:
        return ("refused", str(exc))


def cantools_bytes(msg, signals, values) -> bytes:
    """cantools' encoding, the CRC byte sealed with the bit-by-bit CRC-8."""
    data = dict(zip(signals, values))
    protected = "crc" in [s.name for s in msg.signals]
    if protected:
        data["crc"] = 0
    payload = bytearray(msg.encode(data, scaling=True, strict=True))
    if protected:
        payload[-1] = bitwise_crc8(msg.frame_id, bytes(payload[:-1]))
    return bytes(payload)


def strategies_of(msg) -> list[str]:
    plans = [SignalPlan.of(i, msg.get_signal_by_name(s.name)) for i, s in enumerate(msg.signals) if s.name != "crc"]
    return ["auto", "bits", "struct"] if all(p.struct_code for p in plans) else ["auto", "bits"]


@pytest.mark.parametrize("key,name", MESSAGES)
def test_compiled_encode_is_cantools(key, name):
    msg = msg_of(key, name)
    ref = CantoolsMessageCodec(msg)
    sigs = [msg.get_signal_by_name(s) for s in ref.signals]
    for strategy in strategies_of(msg):
        mc = compile_message(msg, strategy)
        assert mc.signals == ref.signals and mc.protected == ref.protected
        for values in value_tuples(sigs):
            got, want = outcome(mc.encode, values), outcome(ref.encode, values)
            if want[0] == "ok":
                assert got == ("ok", cantools_bytes(msg, ref.signals, values)), (strategy, values)
            else:  # outside the raw bit range (unbounded signals): both refuse
                assert got[0] == "refused", (strategy, values, want)
        # just outside each DBC range: refused with the range error, checked in signal order
        for i, s in enumerate(sigs):
            base = list(value_tuples(sigs)[0])
            for end, away in ((s.minimum, -math.inf), (s.maximum, math.inf)):
                if end is not None:
                    values = (*base[:i], math.nextafter(end, away), *base[i + 1 :])
                    assert outcome(mc.encode, values) == outcome(ref.encode, values)
                    assert outcome(mc.encode, values)[0] == "refused"
        too_many = (0,) * (len(sigs) + 1)
        assert outcome(mc.encode, too_many) == outcome(ref.encode, too_many)


@pytest.mark.parametrize("key,name", MESSAGES)
def test_compiled_decode_is_cantools(key, name):
    msg = msg_of(key, name)
    ref = CantoolsMessageCodec(msg)
    for strategy in strategies_of(msg):
        mc = compile_message(msg, strategy)
        for data in payloads(msg.length, ref.protected, msg.frame_id):
            got = mc.decode(bytearray(data))
            want = msg.decode(data, decode_choices=False, scaling=True)
            assert type(got) is tuple and len(got) == len(ref.signals)
            assert all(same_value(g, want[s]) for g, s in zip(got, ref.signals)), (strategy, data.hex(), got)
            if ref.protected:
                bad = data[:-1] + bytes([data[-1] ^ 0x01])
                assert (
                    outcome(mc.decode, bad) == outcome(ref.decode, bad) == ("rejected", "crc", f"{name}: CRC mismatch")
                )
            short = data[:-1]
            assert outcome(mc.decode, short) == (
                "rejected",
                "dlc",
                f"{name} needs {msg.length} bytes, got {msg.length - 1}",
            )


def test_compiled_motorola_bytes_by_hand():
    """ODD_BE: a = 5 (101) in byte 0 bits 5..3; b = -3 (7 bits 1111101) in byte 0 bits 2..0 and byte 1
    bits 7..4; c = 1234.5 / 0.5 = 0x9A5 in byte 1 bits 3..0 and byte 2: 00101111 11011001 10100101."""
    msg = msg_of("extras", "ODD_BE")
    for strategy in ("auto", "bits"):
        mc = compile_message(msg, strategy)
        assert mc.backend == "bits"
        assert mc.encode((5, -3, 1234.5)) == bytes([0x2F, 0xD9, 0xA5])
        assert mc.decode(bytes([0x2F, 0xD9, 0xA5])) == (5, -3, 1234.5)


def test_compiled_motorola_low_bit_by_hand():
    """BE_LOW: hi = 0xA5 fills byte 0; mid = 0x55 (1010101) byte 1 bits 7..1; lo = 1 byte 1 bit 0: a5 ab."""
    mc = compile_message(msg_of("extras", "BE_LOW"))
    assert mc.encode((0xA5, 0x55, 1)) == bytes([0xA5, 0xAB])
    assert mc.decode(bytes([0xA5, 0xAB])) == (0xA5, 0x55, 1)


def test_compiled_integer_scaling_keeps_every_bit():
    """BIG_SCALED.n has scale 2: 2^60 + 2 is raw 2^59 + 1 exactly (cantools divides with divmod); a
    double has 53 bits, so (2^60 + 2) / 2 in floating point would round to 2^59."""
    msg = msg_of("extras", "BIG_SCALED")
    assert SignalPlan.of(0, msg.get_signal_by_name("n")).kind == "cantools"
    for strategy in ("auto", "bits", "struct"):
        mc = compile_message(msg, strategy)
        assert mc.encode((2**60 + 2,)) == (2**59 + 1).to_bytes(8, "little")
        assert mc.decode((2**59 + 1).to_bytes(8, "little")) == (2**60 + 2,)


def test_compiled_messages_without_values():
    """No signal: one zero byte. Only a crc: the CRC of an empty body over the id 405 = 0x195."""
    for strategy in ("auto", "bits", "struct"):
        assert compile_message(msg_of("extras", "EMPTY"), strategy).encode(()) == b"\x00"
        assert compile_message(msg_of("extras", "EMPTY"), strategy).decode(b"\x00") == ()
        sealed = compile_message(msg_of("extras", "CRC_ONLY"), strategy)
        assert sealed.protected and sealed.signals == ()
        assert sealed.encode(()) == bytes([bitwise_crc8(405, b"")])
        assert sealed.decode(bytes([bitwise_crc8(405, b"")])) == ()


#: (message, signal): its plan, read off the DBC by hand: start, length, big-endian, signed, IEEE float,
#: conversion kind (identity: scale 1 offset 0; linear: a float scale or offset, or a float signal;
#: cantools: integer scale and offset, not 1/0), float32 range past the largest float32; then the struct
#: code, and for Motorola signals the network start 8 (start // 8) + 7 - start % 8 and the shift
#: 8 nbytes - network start - length of the LSB in the big-endian payload int.
PLANS = [
    ("canrig", "NMT", "command", (0, 8, False, False, False, "identity", False), "B", None),  # value table
    ("canrig", "STATUS_1", "actual_torque", (16, 16, False, True, False, "linear", False), "h", None),
    ("canrig", "ENCODERS_1", "motor_position", (0, 32, False, True, False, "identity", False), "i", None),
    ("canrig", "JOINT_POSITION_1", "position", (0, 24, False, False, False, "identity", False), None, None),
    ("layouts", "MOTOROLA", "be16", (7, 16, True, False, False, "identity", False), None, (0, 48)),
    ("layouts", "MOTOROLA", "be12s", (23, 12, True, True, False, "linear", False), None, (16, 36)),
    ("layouts", "MOTOROLA", "be1", (39, 1, True, False, False, "identity", False), None, (32, 31)),
    ("layouts", "MOTOROLA", "be24", (47, 24, True, False, False, "linear", False), None, (40, 0)),
    ("layouts", "MOTOROLA", "le7s", (32, 7, False, True, False, "identity", False), None, None),
    ("layouts", "FLOATS", "f32", (0, 32, False, True, True, "identity", False), "f", None),  # 1e30 < FLT_MAX
    ("layouts", "FLOATS", "f32be", (39, 32, True, True, True, "linear", False), None, (32, 0)),  # 2e30 raw
    ("layouts", "FLOAT_WIDE", "f", (0, 32, False, True, True, "identity", True), None, None),  # 1e300 raw
    ("layouts", "DOUBLE", "f64", (0, 64, False, True, True, "identity", False), "d", None),  # never checked
    ("layouts", "INTSCALE", "a", (0, 16, False, False, False, "cantools", False), "H", None),  # (2, 10)
    ("layouts", "INTSCALE", "c", (24, 8, False, False, False, "cantools", False), "B", None),  # table, (1, -100)
    ("layouts", "WIDE", "u64", (0, 64, False, False, False, "identity", False), "Q", None),
    ("layouts", "GAPPY", "mid8", (8, 8, False, False, False, "identity", False), "B", None),
    ("layouts", "SEALED", "be16", (31, 16, True, False, False, "identity", False), None, (24, 0)),  # 5-byte body
    ("layouts", "UNBOUNDED", "s4", (12, 4, False, True, False, "identity", False), None, None),
    ("extras", "ODD_BE", "a", (5, 3, True, False, False, "identity", False), None, (2, 19)),
    ("extras", "ODD_BE", "b", (2, 7, True, True, False, "identity", False), None, (5, 12)),
    ("extras", "ODD_BE", "c", (11, 12, True, False, False, "linear", False), None, (12, 0)),
    ("extras", "BE_LOW", "mid", (15, 7, True, False, False, "identity", False), None, (8, 1)),
    ("extras", "BE_LOW", "lo", (8, 1, True, False, False, "identity", False), None, (15, 0)),  # byte 1, bit 0
    ("extras", "FLOAT_CHOICE", "fc", (0, 32, False, True, True, "linear", False), "f", None),  # float, (2, 0)
    ("extras", "SCALED_CHOICE", "sc", (0, 8, False, False, False, "linear", False), "B", None),  # table, 0.5
    ("extras", "F_MAX", "m", (0, 32, False, True, True, "identity", False), "f", None),  # exactly FLT_MAX
    ("extras", "F_SCALED", "w", (0, 32, False, True, True, "linear", True), None, None),  # 1e30 / 1e-10
    ("extras", "F_OFFSET", "z", (0, 32, False, True, True, "linear", True), None, None),  # 3e38 + 3e38
    ("extras", "F_OPEN", "o", (0, 32, False, True, True, "identity", True), None, None),  # no range
    ("extras", "I32_OPEN", "i", (0, 32, False, False, False, "identity", False), "I", None),  # an integer
]


@pytest.mark.parametrize("key,name,signal,fields,code,motorola", PLANS)
def test_signal_plans_by_hand(key, name, signal, fields, code, motorola):
    msg = msg_of(key, name)
    index = [s.name for s in msg.signals].index(signal)
    plan = SignalPlan.of(index, msg.get_signal_by_name(signal))
    assert plan == SignalPlan(index, signal, *fields)
    assert plan.struct_code == code
    if motorola is not None:
        assert (plan.network_start(), plan.shift(msg.length - (msg.signals[-1].name == "crc"))) == motorola
    else:
        assert plan.shift(msg.length) == plan.start


def test_compiled_strategy_choice_and_refusals():
    db = DATABASES["canrig"]
    assert CompiledMessageCodec(db.get_message_by_name("ENCODERS_1")).backend == "struct"  # the default: auto
    assert compile_message(db.get_message_by_name("ENCODERS_1")).backend == "struct"
    assert compile_message(db.get_message_by_name("ENCODERS_1"), "struct").backend == "struct"
    assert compile_message(db.get_message_by_name("ENCODERS_1"), "bits").backend == "bits"
    assert compile_message(db.get_message_by_name("JOINT_POSITION_1")).backend == "bits"
    assert compile_message(msg_of("extras", "F_MAX")).backend == "struct"  # float32 holds +-FLT_MAX
    assert compile_message(msg_of("extras", "F_OPEN")).backend == "bits"
    with pytest.raises(ValueError) as exc:
        compile_message(db.get_message_by_name("NMT"), "fast")
    assert str(exc.value) == "strategy 'fast': must be one of auto, struct, bits"
    with pytest.raises(ValueError) as exc:
        compile_message(db.get_message_by_name("JOINT_POSITION_1"), "struct")
    assert str(exc.value) == "JOINT_POSITION_1: layout needs the bits strategy"
    half = cantools.database.can.Message(
        0x10, "HALF", 2, [cantools.database.can.Signal("h", 0, 16, conversion=BaseConversion.factory(is_float=True))]
    )
    with pytest.raises(ValueError) as exc:
        compile_message(half)
    assert str(exc.value) == "HALF.h: 16-bit floats are not supported"


def test_compiled_cannot_encode_names_the_frame_and_the_reason():
    """SEALED_WIDE.a allows 300 in an 8-bit field; UNBOUNDED's fields have no range at all."""
    wide = msg_of("extras", "SEALED_WIDE")
    with pytest.raises(ValueError) as exc:
        compile_message(wide, "bits").encode((300,))
    assert (
        str(exc.value)
        == "SEALED_WIDE: cannot encode {'a': 300, 'crc': 0}: unsigned raw value 300 of a does not fit in 8 bits"
    )
    with pytest.raises(ValueError) as exc:
        compile_message(wide, "struct").encode((300,))
    assert str(exc.value) == "SEALED_WIDE: cannot encode {'a': 300, 'crc': 0}: ubyte format requires 0 <= number <= 255"
    assert compile_message(wide, "bits").encode((255,)) == bytes([0xFF, bitwise_crc8(403, b"\xff")])
    open_ = compile_message(msg_of("layouts", "UNBOUNDED"))
    with pytest.raises(ValueError) as exc:
        open_.encode((4096, 0))
    assert (
        str(exc.value)
        == "UNBOUNDED: cannot encode {'u12': 4096, 's4': 0}: unsigned raw value 4096 of u12 does not fit in 12 bits"
    )
    with pytest.raises(ValueError) as exc:
        open_.encode((0, -9))
    assert (
        str(exc.value)
        == "UNBOUNDED: cannot encode {'u12': 0, 's4': -9}: signed raw value -9 of s4 does not fit in 4 bits"
    )
    # s4 = -8 = 0b1000 in bits 15..12, u12 = 0xFFF: ff 8f
    assert open_.encode((4095, -8)) == b"\xff\x8f"
    with pytest.raises(ValueError) as exc:
        compile_message(msg_of("extras", "F_OPEN")).encode((10**400,))
    assert str(exc.value).startswith("F_OPEN: cannot encode {'o': 1")


def test_compiled_float32_overflows_to_infinity_like_cantools():
    """Past the largest float32 a value packs as +-inf: 0x7F800000 and 0xFF800000, little-endian."""
    mc = compile_message(msg_of("extras", "F_OPEN"))
    assert mc.encode((1e39,)) == bytes.fromhex("0000807f")
    assert mc.encode((-1e39,)) == bytes.fromhex("000080ff")
    assert mc.encode((FLT_MAX,)) == bytes.fromhex("ffff7f7f")
    assert mc.decode(bytes.fromhex("0000807f")) == (math.inf,)


def test_compiled_source_is_kept_and_shown_in_tracebacks():
    mc = compile_message(DATABASES["canrig"].get_message_by_name("SYNC"))
    filename = f"<canrig codec SYNC ({mc.backend})>"
    assert mc.source.startswith("def encode(values):\n") and "\ndef decode(data):\n" in mc.source
    assert linecache.getlines(filename) == mc.source.splitlines(True)
    assert linecache.getline(filename, 1) == "def encode(values):\n"
