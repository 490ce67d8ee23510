"""Velocity estimation from positions only.

- :class:`BackwardDifference` (as paper A's experiments do): ``v_k = (x_k - x_{k-1}) / T`` with
  ``v_0 = 0``.
- :class:`PseudoVelocityFilter`: paper B's linear filter (eq. 2 of Liu et al. 2009) that turns the
  position error into a pseudo-velocity error, so no velocity is measured.

The period ``T`` is always the fixed control period, never a measured time, so each estimate is a
pure function of the samples.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from canrig.runtime.configfile import require

__all__ = ["BackwardDifference", "PseudoVelocityFilter", "PseudoVelocityParams"]


class BackwardDifference:
    """Backward-difference velocity of *n* channels.

    :param n: number of channels.
    :param period_s: sample period T (s), > 0.
    """

    def __init__(self, n: int, period_s: float) -> None:
        if not period_s > 0:
            raise ValueError(f"period_s = {period_s}: must be > 0")
        self.n = n
        self._inv_t = 1.0 / period_s
        self._prev: tuple[float, ...] | None = None
        self.velocity: list[float] = [0.0] * n

    def reset(self) -> None:
        """Forget the history: the next update returns zero velocity."""
        self._prev = None
        self.velocity = [0.0] * self.n

    def update(self, positions: Sequence[float], elapsed_periods: int = 1) -> list[float]:
        """Feed positions (rad) of this tick; returns the velocities (rad/s).

        :param elapsed_periods: periods since the previous sample (more than 1 after a skipped
            or held tick).
        """
        prev = self._prev
        if prev is None:
            self.velocity = [0.0] * self.n
        else:
            inv = self._inv_t / elapsed_periods
            self.velocity = [(p - q) * inv for p, q in zip(positions, prev)]
        self._prev = positions if type(positions) is tuple else tuple(positions)  # kept, never changed
        return self.velocity


@dataclass(frozen=True)
class PseudoVelocityParams:
    """Table ``[controller.pseudo_velocity]``: U = mu I of eq. 2 (Liu 2009)."""

    #: mu, the filter's bandwidth (1/s); paper: 500.
    mu: float = 500.0

    def __post_init__(self) -> None:
        require(self.mu > 0, "mu", self.mu, "must be > 0 (eq. 2 of Liu 2009)")


class PseudoVelocityFilter:
    """``xi = r + U e``, ``r' = -U xi`` (eq. 2 of Liu 2009), per joint, ``U = mu I``.

    Equivalently ``xi' = U (e' - xi)``: xi follows the error's velocity with bandwidth mu. The
    state r starts at **r(0) = 0**, so ``xi(0) = mu e(0)``: with a non-zero initial error that is a
    spike, which is what makes the linear law ask for 66 Nm at start (paper B, Fig. 6).

    Discretised exactly with a zero-order hold on e over each period T (``r' = -mu r - mu^2 e``
    is linear, so with ``a = exp(-mu T)``)::

        xi_k     = r_k + mu e_k
        r_{k+1}  = a r_k - (1 - a) mu e_k

    (forward Euler would need ``mu T < 2`` to be stable at all; this is exact for any mu T).

    What the sampled xi reads: for an error ramp ``e = v t`` it settles at
    ``v mu T / (1 - exp(-mu T))``, **1.27 v** for the paper's mu = 500 at 1 kHz. xi_k is the
    filter's output just after the held error steps to e_k (where the continuous xi jumps by
    ``mu (e_k - e_{k-1})``); averaged over the period it is exactly v. So at 1 kHz the sampled
    law's effective derivative gain is about 27 % above the continuous one; it tends to 1 as
    ``mu T -> 0``.

    :param params: mu.
    :param n: number of joints.
    :param period_s: control period T (s).
    """

    def __init__(self, params: PseudoVelocityParams, n: int, period_s: float) -> None:
        if not period_s > 0:
            raise ValueError(f"period_s = {period_s}: must be > 0")
        self.mu = params.mu
        self.n = n
        self.a = math.exp(-params.mu * period_s)
        self.reset()

    def reset(self) -> None:
        """r = 0 (the paper's initial state)."""
        self.r = [0.0] * self.n
        self.xi = [0.0] * self.n

    def update(self, e: Sequence[float]) -> list[float]:
        """Feed this tick's position errors (rad); returns xi (rad/s) and advances r."""
        mu, a = self.mu, self.a
        xi = [r + mu * ei for r, ei in zip(self.r, e)]
        self.r = [a * r - (1.0 - a) * mu * ei for r, ei in zip(self.r, e)]
        self.xi = xi
        return xi
