"""Encoder quantisation and wrap-around, rig side and firmware side."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from canrig.firmware_py.feedback import UnwrappedAngle
from canrig.rig_sim.encoders import AbsoluteEncoder, IncrementalEncoder

TWO_PI = 2 * math.pi


def test_incremental_quantises_by_floor():
    enc = IncrementalEncoder(400_000)
    step = TWO_PI / 400_000
    assert enc.counts(0.0) == 0
    assert enc.counts(0.999 * step) == 0
    assert enc.counts(1.001 * step) == 1
    assert enc.counts(-0.5 * step) == -1
    assert enc.counts(TWO_PI + 1e-9) == 400_000


def test_incremental_wraps_as_int32():
    enc = IncrementalEncoder(400_000)
    turns_to_wrap = 2**31 / 400_000  # 5368.7 turns
    below = enc.counts((turns_to_wrap - 0.001) * TWO_PI)
    above = enc.counts((turns_to_wrap + 0.001) * TWO_PI)
    assert 0 < below <= 2**31 - 1
    assert -(2**31) <= above < 0


def test_absolute_single_turn():
    enc = AbsoluteEncoder(65_536)
    assert enc.counts(0.0) == 0
    assert enc.counts(-1e-9) == 65_535
    assert enc.counts(math.pi) == 32_768
    assert enc.counts(TWO_PI) == 0
    assert enc.counts(0.6) == math.floor(0.6 * 65_536 / TWO_PI)


def test_firmware_reads_negative_absolute_angles():
    ang = UnwrappedAngle(65_536, 65_536, signed_raw=False)
    assert ang.update(65_535) == pytest.approx(-TWO_PI / 65_536)


@settings(max_examples=60, deadline=None)
@given(start=st.floats(-3.0, 3.0), speed=st.floats(-50.0, 50.0))
def test_unwrap_follows_the_motion_across_wraps(start, speed):
    """Rig encoder -> firmware unwrap reproduces the angle to one count, across the wrap."""
    for cpr, enc, mod, signed in (
        (131_072, AbsoluteEncoder(131_072), 131_072, False),
        (65_536, AbsoluteEncoder(65_536), 65_536, False),
    ):
        fw = UnwrappedAngle(cpr, mod, signed)
        for k in range(400):
            angle = start + speed * k * 1e-3
            got = fw.update(enc.counts(angle))
            assert got == pytest.approx(angle, abs=TWO_PI / cpr + 1e-9)


def test_unwrap_int32_wrap():
    cpr = 400_000
    enc = IncrementalEncoder(cpr)
    fw = UnwrappedAngle(cpr, 1 << 32, signed_raw=True)
    base = (2**31 / cpr) * TWO_PI  # the angle at which int32 wraps
    fw.update(enc.counts(base - 0.01))
    got = fw.update(enc.counts(base + 0.01))
    assert got == pytest.approx(base + 0.01, abs=TWO_PI / cpr * 2)
