"""FIR digital-filter (FIR-DF) motion planner of paper A (eqs. 6-18 of Yin et al. 2018).

The base trajectory ``g`` is passed through a finite impulse train:

    theta_d(t) = sum_{n=0..N} c_n g(t - n T),       T = Tp / N            (eq. 6)

with even-symmetric coefficients designed by the Fourier series of an ideal low-pass amplitude
response ``W(phi)`` (``phi = omega T``) that is 1 up to ``phi_B`` and 0 beyond ``phi_C``:

    a_0 = (phi_B + phi_C) / pi                                            (eq. 18)
    a_k = 2 [cos(k phi_B) - cos(k phi_C)] / (pi k^2 (phi_C - phi_B)),  k = 1..L
    c_L = a_0 / 2,  c_j = a_|j-L| / 2,  L = N / 2                          (eq. 16)
    W(phi) = sum_n c_n cos((n - L) phi)                                    (eq. 14)

**Misprint handled here:** eq. 9 requires ``sum c_n = 1`` (so the link lands on target), but the
coefficients of eq. 18 sum to 1.0607 for the paper's N = 8, Tp = 1 s, omega_B = 2, omega_C = 8.5
rad/s. With ``normalise = true`` (default) they are divided by their sum; after that
``|W| < 5 %`` from about 8.8 to 41.4 rad/s (the paper's "9-42 rad/s"). The shaped motion ends at
``2 t1 + Tp = 1.6 s``. The planner is an :class:`~canrig.firmware_py.plan.shaper.ImpulseShaper` with
impulses ``(c_n, n T)``, the same implementation as the ZVDD shaper.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from canrig.firmware_py.plan.shaper import Impulses, ImpulseShaper
from canrig.runtime.configfile import require

__all__ = ["FirParams", "FirPlanner", "amplitude_response", "fir_coefficients", "fir_impulses"]


@dataclass(frozen=True)
class FirParams:
    """Table ``[controller.fir]``."""

    #: N, even: N + 1 impulses.
    n: int = 8
    #: Tp = N T, the delay the filter adds (s).
    tp_s: float = 1.0
    #: omega_B, edge of the pass band (rad/s).
    omega_b_rad_s: float = 2.0
    #: omega_C, start of the stop band (rad/s).
    omega_c_rad_s: float = 8.5
    #: Divide the coefficients by their sum (eq. 9); the printed ones sum to 1.0607.
    normalise: bool = True

    def __post_init__(self) -> None:
        require(self.n >= 2 and self.n % 2 == 0, "n", self.n, "must be an even integer >= 2 (even symmetry, eq. 14)")
        require(self.tp_s > 0, "tp_s", self.tp_s, "must be > 0")
        require(self.omega_b_rad_s >= 0, "omega_b_rad_s", self.omega_b_rad_s, "must be >= 0")
        require(
            self.omega_c_rad_s > self.omega_b_rad_s,
            "omega_c_rad_s",
            self.omega_c_rad_s,
            f"must be > omega_b_rad_s = {self.omega_b_rad_s}",
        )

    @property
    def spacing_s(self) -> float:
        """T = Tp / N (s)."""
        return self.tp_s / self.n


def fir_coefficients(p: FirParams, normalise: bool | None = None) -> tuple[float, ...]:
    """The N + 1 impulse amplitudes ``c_0..c_N`` (eqs. 16, 18).

    :param normalise: override ``p.normalise``.
    """
    t = p.spacing_s
    phi_b, phi_c = p.omega_b_rad_s * t, p.omega_c_rad_s * t
    half = p.n // 2
    a = [(phi_b + phi_c) / math.pi]
    for k in range(1, half + 1):
        a.append(2.0 * (math.cos(k * phi_b) - math.cos(k * phi_c)) / (math.pi * k * k * (phi_c - phi_b)))
    c = [a[abs(j - half)] / 2.0 for j in range(p.n + 1)]
    if p.normalise if normalise is None else normalise:
        s = sum(c)
        c = [v / s for v in c]
    return tuple(c)


def amplitude_response(coeffs: tuple[float, ...], omega_rad_s: float, spacing_s: float) -> float:
    """``W(phi)`` of eq. 14 at ``phi = omega T`` (signed; ``|W|`` is the residual ratio)."""
    half = (len(coeffs) - 1) / 2.0
    phi = omega_rad_s * spacing_s
    return sum(c * math.cos((n - half) * phi) for n, c in enumerate(coeffs))


def fir_impulses(p: FirParams, normalise: bool | None = None) -> Impulses:
    """The FIR-DF as an impulse train ``((c_n, n T), ...)`` (eq. 7)."""
    return tuple((c, n * p.spacing_s) for n, c in enumerate(fir_coefficients(p, normalise)))


class FirPlanner(ImpulseShaper):
    """``theta_d(t) = sum c_n g(t - n T)`` with exact derivatives (an impulse shaper).

    :param base: the base trajectory, ``g(t) -> (pos, vel, acc)``.
    :param coeffs: impulse amplitudes ``c_0..c_N``.
    :param spacing_s: impulse spacing T (s).
    :param base_duration_s: when the base trajectory comes to rest (s).
    """

    def __init__(
        self,
        base: Callable[[float], tuple[float, float, float]],
        coeffs: tuple[float, ...],
        spacing_s: float,
        base_duration_s: float,
    ) -> None:
        super().__init__(base, [(c, n * spacing_s) for n, c in enumerate(coeffs)], base_duration_s)
        self.coeffs = tuple(coeffs)
        self.spacing_s = spacing_s
