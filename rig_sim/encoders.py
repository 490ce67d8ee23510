"""Encoders: quantisation to counts and wrap-around, as the hardware reports them.

Positions only; velocities are the controller's business. An optional Gaussian noise (in counts,
from the rig's seeded RNG) is added before quantisation.
"""

from __future__ import annotations

import math
import random

__all__ = ["AbsoluteEncoder", "IncrementalEncoder"]

_TWO_PI = 2.0 * math.pi


class IncrementalEncoder:
    """Multi-turn incremental encoder, reported as a wrapping signed integer.

    :param counts_per_rev: counts per output revolution (MR-1000-3 x4 x100 gear: 400 000).
    :param bits: width of the reported integer (32: int32, wraps from 2**31-1 to -2**31).
    """

    def __init__(self, counts_per_rev: int, bits: int = 32) -> None:
        if counts_per_rev <= 0:
            raise ValueError(f"counts_per_rev = {counts_per_rev}: must be > 0")
        self.counts_per_rev = counts_per_rev
        self._scale = counts_per_rev / _TWO_PI
        self._mod = 1 << bits
        self._half = 1 << (bits - 1)

    def counts(self, angle_rad: float, noise_counts: float = 0.0, rng: random.Random | None = None) -> int:
        """Counts for *angle_rad*: floor quantisation, then two's-complement wrap."""
        raw = angle_rad * self._scale
        if noise_counts and rng is not None:
            raw += rng.gauss(0.0, noise_counts)
        c = math.floor(raw)
        return (c + self._half) % self._mod - self._half


class AbsoluteEncoder:
    """Single-turn absolute encoder: counts in ``[0, counts_per_rev)``, 0 at angle 0.

    :param counts_per_rev: 65 536 for the SEA link (16 bit), 131 072 for the arm joints (17 bit).
    """

    def __init__(self, counts_per_rev: int) -> None:
        if counts_per_rev <= 0:
            raise ValueError(f"counts_per_rev = {counts_per_rev}: must be > 0")
        self.counts_per_rev = counts_per_rev
        self._scale = counts_per_rev / _TWO_PI

    def counts(self, angle_rad: float, noise_counts: float = 0.0, rng: random.Random | None = None) -> int:
        """Counts for *angle_rad*: floor quantisation, then wrap into one turn."""
        raw = angle_rad * self._scale
        if noise_counts and rng is not None:
            raw += rng.gauss(0.0, noise_counts)
        return math.floor(raw) % self.counts_per_rev
