"""The compiled codec is bit-identical to cantools, both directions, on every message.

For every message of the contract (and of ``tests/data/layouts.dbc``, a DBC of awkward layouts the
contract does not use yet: Motorola signals, odd widths and offsets, floats, integer scaling,
negative scale, 64-bit, unbounded ranges), with both compiled strategies:

- encode: over the full signal ranges (minimum, maximum, negative, on the raw grid, on .5 of a
  raw step, arbitrary floats, ints for scaled signals), the bytes equal cantools' encoding with the
  CRC sealed; values outside the range (and NaN) are refused with the very same message;
- decode: of any payload cantools can read, the values equal cantools' with the same Python types
  and the same float bits; of arbitrary bytes (any length, any CRC), both accept with equal values
  or both reject for the same reason.
"""

from __future__ import annotations

import math
from pathlib import Path

import cantools
import pytest
from codec_support import same_value
from hypothesis import given, settings
from hypothesis import strategies as st

from canrig.dbc import load_database
from canrig.dbc.codec import Codec
from canrig.dbc.compiled import CompiledMessageCodec
from canrig.dbc.e2e import crc8
from canrig.dbc.errors import ContractError, FrameError

LAYOUTS = Path(__file__).parent / "data" / "layouts.dbc"
DATABASES = {
    "canrig": load_database(),
    "layouts": cantools.database.load_file(str(LAYOUTS), database_format="dbc", strict=True),
}
REFERENCE = {k: Codec(db, "cantools") for k, db in DATABASES.items()}
COMPILED = {(k, b): Codec(db, b) for k, db in DATABASES.items() for b in ("compiled", "bits")}
CASES = [(k, b, m.name) for k, db in DATABASES.items() for b in ("compiled", "bits") for m in db.messages]
EXAMPLES = 100


def _bounds(sig) -> tuple[float, float]:
    """The physical range to draw from: the DBC's, or the raw bit range when it has none."""
    if sig.conversion.is_float:
        return sig.minimum, sig.maximum
    n = sig.length
    raw_lo, raw_hi = (-(1 << (n - 1)), (1 << (n - 1)) - 1) if sig.is_signed else (0, (1 << n) - 1)
    ends = sorted((raw_lo * sig.scale + sig.offset, raw_hi * sig.scale + sig.offset))
    lo = sig.minimum if sig.minimum is not None else ends[0] - 3 * abs(sig.scale)
    hi = sig.maximum if sig.maximum is not None else ends[1] + 3 * abs(sig.scale)
    return lo, hi


def physical(sig) -> st.SearchStrategy:
    """Values inside the signal's range (or around the bit range when the DBC gives none)."""
    lo, hi = _bounds(sig)
    parts = [st.sampled_from([lo, hi]), st.floats(float(lo), float(hi)).filter(lambda v: lo <= v <= hi)]
    if sig.conversion.is_float:
        parts.append(st.integers(math.ceil(lo), math.floor(hi)))
        if sig.length == 32:
            parts.append(st.floats(width=32, allow_nan=False, allow_infinity=False).filter(lambda v: lo <= v <= hi))
        return st.one_of(parts)
    sc, off = sig.scale, sig.offset
    r_lo, r_hi = sorted(((lo - off) / sc, (hi - off) / sc))
    r_lo, r_hi = math.ceil(r_lo), math.floor(r_hi)
    on_grid = st.integers(r_lo, r_hi).map(lambda r: r * sc + off)
    half = st.integers(r_lo, r_hi - 1).map(lambda r: (r + 0.5) * sc + off).filter(lambda v: lo <= v <= hi)
    ints = st.integers(math.ceil(lo), math.floor(hi))
    return st.one_of([*parts, on_grid, half, ints])


def outside(sig) -> st.SearchStrategy:
    """Values just or far outside the DBC range, and NaN."""
    parts = [st.just(math.nan)]
    lo, hi = sig.minimum, sig.maximum
    if lo is not None:
        parts.append(st.floats(max_value=float(lo), allow_nan=False).filter(lambda v: v < lo))
        parts.append(st.just(math.nextafter(lo, -math.inf)))
    if hi is not None:
        parts.append(st.floats(min_value=float(hi), allow_nan=False).filter(lambda v: v > hi))
        parts.append(st.just(math.nextafter(hi, math.inf)))
    return st.one_of(parts)


def _case(key, backend, name):
    db = DATABASES[key]
    msg = db.get_message_by_name(name)
    mc, ref = COMPILED[(key, backend)][name], REFERENCE[key][name]
    sigs = [msg.get_signal_by_name(s) for s in mc.signals]
    return msg, mc, ref, sigs


def cantools_encode(msg, mc, values) -> bytes:
    """cantools' encoding, CRC sealed the way the contract says (independent of both codecs)."""
    data = dict(zip(mc.signals, values))
    if mc.protected:
        data["crc"] = 0
    payload = bytearray(msg.encode(data, scaling=True, strict=True))
    if mc.protected:
        payload[-1] = crc8(msg.frame_id, payload[:-1])
    return bytes(payload)


def outcome(fn, arg):
    try:
        return ("ok", fn(arg))
    except FrameError as exc:
        return ("rejected", exc.reason)
    except ValueError as exc:
        return ("refused", str(exc))


def same_values(a, b) -> bool:
    return len(a) == len(b) and all(same_value(x, y) for x, y in zip(a, b))


def test_every_case_is_compiled():
    assert all(isinstance(COMPILED[(k, b)][n], CompiledMessageCodec) for k, b, n in CASES)
    strategies = {COMPILED[("canrig", "compiled")][m.name].backend for m in DATABASES["canrig"].messages}
    assert strategies == {"struct", "bits"}  # JOINT_POSITION's 24-bit field takes the bits path


@pytest.mark.parametrize("key,backend,name", CASES)
def test_encode_is_cantools(key, backend, name):
    msg, mc, ref, sigs = _case(key, backend, name)

    @settings(max_examples=EXAMPLES, deadline=None)
    @given(st.tuples(*[physical(s) for s in sigs]))
    def check(values):
        got, want = outcome(mc.encode, values), outcome(ref.encode, values)
        if want[0] == "ok":
            assert got == want
            assert got[1] == cantools_encode(msg, mc, values)
        else:  # out of the raw bit range (unbounded or 64-bit signals): both refuse
            assert got[0] == "refused", (values, want)

    check()


@pytest.mark.parametrize("key,backend,name", [c for c in CASES if c[0] == "canrig" or c[2] != "UNBOUNDED"])
def test_encode_refuses_like_cantools(key, backend, name):
    _msg, mc, ref, sigs = _case(key, backend, name)
    bad = [i for i, s in enumerate(sigs) if s.minimum is not None or s.maximum is not None or not s.conversion.is_float]

    @settings(max_examples=EXAMPLES // 4, deadline=None)
    @given(st.tuples(*[physical(s) for s in sigs]), st.sampled_from(bad), st.data())
    def check(values, i, data):
        values = list(values)
        values[i] = data.draw(outside(sigs[i]))
        got, want = outcome(mc.encode, tuple(values)), outcome(ref.encode, tuple(values))
        if sigs[i].conversion.is_float and math.isnan(values[i]):
            assert got[0] == want[0] == "ok" and got[1] == want[1]  # NaN passes the range check
        else:
            assert got[0] == "refused" and got == want

    if bad:
        check()


@pytest.mark.parametrize("key,backend,name", CASES)
def test_decode_is_cantools(key, backend, name):
    msg, mc, ref, _sigs = _case(key, backend, name)
    body = msg.length - 1 if mc.protected else msg.length

    @settings(max_examples=EXAMPLES, deadline=None)
    @given(st.binary(min_size=body, max_size=body))
    def check(raw):
        data = raw + bytes([crc8(msg.frame_id, raw)]) if mc.protected else raw
        got = mc.decode(bytearray(data))  # what python-can hands over
        want = msg.decode(data, decode_choices=False, scaling=True)
        assert same_values(got, tuple(want[s] for s in mc.signals))
        assert same_values(got, ref.decode(data))

    check()


@pytest.mark.parametrize("key,backend,name", CASES)
def test_decode_of_arbitrary_bytes_agrees(key, backend, name):
    msg, mc, ref, _sigs = _case(key, backend, name)

    @settings(max_examples=EXAMPLES, deadline=None)
    @given(st.one_of(st.binary(min_size=msg.length, max_size=msg.length), st.binary(max_size=9)))
    def check(data):
        got, want = outcome(mc.decode, data), outcome(ref.decode, data)
        assert got[0] == want[0]
        if got[0] == "ok":
            assert same_values(got[1], want[1])
        else:
            assert got == want

    check()


@pytest.mark.parametrize("key,backend,name", [c for c in CASES if c[1] == "compiled"])
def test_wrong_number_of_values_same_error(key, backend, name):
    _, mc, ref, _ = _case(key, backend, name)
    values = (0,) * (len(mc.signals) + 1)
    assert outcome(mc.encode, values) == outcome(ref.encode, values)
    assert outcome(mc.encode, values)[0] == "refused"


MULTIPLEXED = """VERSION ""
BS_:
BU_: A B
BO_ 264 MUXED: 3 A
 SG_ mux M : 0|8@1+ (1,0) [0|1] "" B
 SG_ x m0 : 8|8@1+ (1,0) [0|255] "" B
 SG_ y m1 : 8|16@1+ (1,0) [0|65535] "" B
"""


@pytest.mark.parametrize("backend", ["compiled", "bits", "cantools"])
def test_a_multiplexed_message_is_refused_at_load(backend):
    db = cantools.database.load_string(MULTIPLEXED, database_format="dbc")
    with pytest.raises(ContractError, match="MUXED: multiplexed"):
        Codec(db, backend)
