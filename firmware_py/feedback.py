"""Encoder counts to radians, with wrap-around tracking.

Both encoder kinds wrap: the motor's int32 multi-turn counter at 2**32, a single-turn absolute
encoder at one revolution. :class:`UnwrappedAngle` follows the wraps by taking, from one sample to
the next, the shortest way round (valid while the axis moves less than half the modulus per
period, i.e. any physical speed).
"""

from __future__ import annotations

import math

__all__ = ["UnwrappedAngle"]


class UnwrappedAngle:
    """Counts to a continuous angle.

    :param counts_per_rev: counts per output revolution.
    :param modulus: where the raw counts wrap (2**32 for an int32 counter, *counts_per_rev* for a
        single-turn absolute encoder).
    :param signed_raw: raw values are already signed (int32); otherwise the first sample is read
        as an angle in [-pi, pi).
    """

    def __init__(self, counts_per_rev: int, modulus: int, signed_raw: bool) -> None:
        if counts_per_rev <= 0 or modulus <= 0:
            raise ValueError(f"counts_per_rev = {counts_per_rev}, modulus = {modulus}: must be > 0")
        self.counts_per_rev = counts_per_rev
        self.modulus = modulus
        self._half = modulus // 2
        self._signed = signed_raw
        self._scale = 2.0 * math.pi / counts_per_rev
        self._last: int | None = None
        self._acc = 0

    def reset(self) -> None:
        """Forget the history (the next sample starts a new track)."""
        self._last = None
        self._acc = 0

    def peek(self, raw: int) -> float:
        """Angle (rad) for raw count *raw*, without moving the track (see :meth:`commit`)."""
        last = self._last
        if last is None:
            acc = raw
            if not self._signed and raw >= self.counts_per_rev // 2:
                acc = raw - self.counts_per_rev
        else:
            half, mod = self._half, self.modulus
            acc = self._acc + ((raw - last + half) % mod - half)
        self._peeked = (raw, acc)
        return acc * self._scale

    def commit(self) -> None:
        """Accept the sample of the last :meth:`peek`."""
        self._last, self._acc = self._peeked

    def update(self, raw: int) -> float:
        """Angle (rad) for raw count *raw*, accepted."""
        angle = self.peek(raw)
        self.commit()
        return angle
