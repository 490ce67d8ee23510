"""Undamped ZVDD input shaper: paper A's "IS" baseline (section 4.1, Table 1 of Yin et al. 2018).

The zero-vibration-and-double-derivative shaper for an undamped mode of frequency ``omega``
(textbook, Singhose; damping ratio 0) has four impulses

    A = (1/8, 3/8, 3/8, 1/8)   at   t = (0, T/2, T, 3T/2),     T = 2 pi / omega

so its residual ratio (:func:`~canrig.firmware_py.plan.shaper.residual_ratio`) at a frequency ``w`` is
``V(w) = |cos(pi w / (2 omega))|^3``: zero at the design frequency, with zero first and second
derivatives there, which is what buys its robustness. With the paper's ``omega = 11.5 rad/s``
the times are 0, 0.273, 0.546 and 0.819 s, as in Table 1.

**Misprint handled here:** Table 1 prints the amplitudes 0, 0.3125, 0.5, 0.1875 at those times.
That train still cancels the mode at 11.5 rad/s (its last three impulses, 5/16, 8/16, 3/16
spaced T/2 apart, sum to zero there), but it is not a ZVDD shaper: its first impulse is empty (a
pure delay of 0.273 s), the amplitudes belong to no ZVD/ZVDD shaper of any damping (a damped ZVD
needs 1 : 2K : K^2, these are 1 : 1.6 : 0.6), and its residual grows linearly off the design
frequency (V = 0.046 at +/-10 %, against 0.0038 for the textbook ZVDD). :ref:`design-misprints` treats it as a
misprint; we implement the textbook shaper above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from canrig.firmware_py.plan.shaper import Impulses
from canrig.runtime.configfile import require

__all__ = ["TABLE1_AS_PRINTED", "ZvddParams", "zvdd_impulses"]

#: Paper A's Table 1 as printed (amplitude, time s): a misprint, kept for the docs and tests.
TABLE1_AS_PRINTED: Impulses = ((0.0, 0.0), (0.3125, 0.273), (0.5, 0.546), (0.1875, 0.819))


@dataclass(frozen=True)
class ZvddParams:
    """Table ``[controller.zvdd]``."""

    #: omega, the mode the shaper is designed for (rad/s); paper A: 11.5.
    omega_rad_s: float = 11.5

    def __post_init__(self) -> None:
        require(self.omega_rad_s > 0, "omega_rad_s", self.omega_rad_s, "must be > 0")

    @property
    def period_s(self) -> float:
        """T = 2 pi / omega (s)."""
        return 2.0 * math.pi / self.omega_rad_s


def zvdd_impulses(p: ZvddParams) -> Impulses:
    """The four ZVDD impulses ``((1/8, 0), (3/8, T/2), (3/8, T), (1/8, 3T/2))``."""
    half = p.period_s / 2.0
    return ((0.125, 0.0), (0.375, half), (0.375, 2.0 * half), (0.125, 3.0 * half))
