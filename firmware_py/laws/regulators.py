"""Paper A's PD-type set-point regulators for the SEA (eqs. 38-40 of Yin et al. 2018).

All three regulate the motor towards the static equilibrium of the target, ignoring any planned
trajectory (the SEA law interface passes one; these laws do not read it):

    theta_p = q_d + G sin(q_d) / K                                         (eq. 38)

- **SGC**, PD + static gravity compensation (eq. 38):
  ``tau = Kp (theta_p - theta) - Kd theta' + G sin(q_d)``; paper: Kp = 8, Kd = 1.8.
- **OGC**, PD + online gravity compensation (eq. 39):
  ``tau = Kp (theta_p - theta) - Kd theta' + G sin(theta~)``, ``theta~ = theta - G sin(q_d) / K``;
  paper: Kp = 12, Kd = 1.5.
- **ESC**, energy shaping (eq. 40):
  ``tau = G sin(qb) - K / (G cos qb + K) Kp (qb - q_d) - Kd theta'``, where ``qb`` solves the link's
  static equilibrium for the measured motor angle, ``G sin(qb) = K (theta - qb)``, by
  Newton-Raphson ``qb_j = qb_{j-1} - [G sin qb_{j-1} - K (theta - qb_{j-1})] / (G cos qb_{j-1} + K)``
  with the paper's tolerance 0.001 rad; paper: Kp = 20, Kd = 1.8.

Ours (the paper is silent): the Newton iteration stops when a step is smaller than the tolerance
or after ``max_iterations`` steps (then the last iterate is used and counted as non-converged); it
is warm-started from the previous tick's solution, and the very first solve starts from the
linearised solution ``K theta / (K + G)``. With K > G the residual is strictly increasing in qb,
so the root is unique.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from canrig.runtime.configfile import require

__all__ = ["EscGains", "EscLaw", "NewtonResult", "OgcGains", "OgcLaw", "SgcGains", "SgcLaw", "solve_link_equilibrium"]


def _check_pd(kp: float, kd: float) -> None:
    require(kp > 0, "kp", kp, "must be > 0")
    require(kd >= 0, "kd", kd, "must be >= 0")


@dataclass(frozen=True)
class SgcGains:
    """Table ``[controller.sgc]``: eq. 38 of Yin 2018."""

    #: Kp1 (Nm/rad).
    kp: float = 8.0
    #: Kd1 (Nm s/rad).
    kd: float = 1.8

    def __post_init__(self) -> None:
        _check_pd(self.kp, self.kd)


@dataclass(frozen=True)
class OgcGains:
    """Table ``[controller.ogc]``: eq. 39 of Yin 2018."""

    #: Kp2 (Nm/rad).
    kp: float = 12.0
    #: Kd2 (Nm s/rad).
    kd: float = 1.5

    def __post_init__(self) -> None:
        _check_pd(self.kp, self.kd)


@dataclass(frozen=True)
class EscGains:
    """Table ``[controller.esc]``: eq. 40 of Yin 2018 and its Newton-Raphson solve."""

    #: Kp3 (Nm/rad).
    kp: float = 20.0
    #: Kd3 (Nm s/rad).
    kd: float = 1.8
    #: Newton-Raphson stops when a step is below this (rad); paper: 0.001.
    tolerance_rad: float = 0.001
    #: Iteration cap per tick.
    max_iterations: int = 20

    def __post_init__(self) -> None:
        _check_pd(self.kp, self.kd)
        require(self.tolerance_rad > 0, "tolerance_rad", self.tolerance_rad, "must be > 0")
        require(self.max_iterations >= 1, "max_iterations", self.max_iterations, "must be >= 1")


class _Regulator:
    """Set point and model shared by the three regulators.

    :param stiffness_nm_per_rad: the controller's K (Nm/rad).
    :param gravity_nm: the controller's G (Nm).
    :param target_rad: q_d (rad).
    """

    log_columns: tuple[str, ...] = ("e_rad", "gravity_nm")

    def __init__(self, stiffness_nm_per_rad: float, gravity_nm: float, target_rad: float) -> None:
        if not stiffness_nm_per_rad > 0:
            raise ValueError(f"stiffness_nm_per_rad = {stiffness_nm_per_rad}: must be > 0")
        self.k = stiffness_nm_per_rad
        self.g = gravity_nm
        self.q_d = target_rad
        #: theta_p = q_d + G sin(q_d) / K (rad).
        self.theta_p = target_rad + gravity_nm * math.sin(target_rad) / stiffness_nm_per_rad
        self.e = self.gravity_term = 0.0

    def reset(self) -> None:
        """No state beyond the logged terms."""
        self.e = self.gravity_term = 0.0

    def log_row(self) -> tuple[float, ...]:
        """Values of :attr:`log_columns` after the last update."""
        return (self.e, self.gravity_term)


class SgcLaw(_Regulator):
    """PD + static gravity compensation (eq. 38).

    :param gains: Kp, Kd.

    Terms of the last update: :attr:`e` = theta_p - theta (rad), :attr:`gravity_term` (Nm).
    """

    def __init__(self, gains: SgcGains, stiffness_nm_per_rad: float, gravity_nm: float, target_rad: float) -> None:
        super().__init__(stiffness_nm_per_rad, gravity_nm, target_rad)
        self.gains = gains

    def update(self, theta_d: float, theta_d_dot: float, theta: float, theta_dot: float, q: float) -> float:
        """Motor torque (Nm). *theta_d*, *theta_d_dot* and *q* are not used (a set-point law)."""
        self.e = self.theta_p - theta
        self.gravity_term = self.g * math.sin(self.q_d)
        return self.gains.kp * self.e - self.gains.kd * theta_dot + self.gravity_term


class OgcLaw(_Regulator):
    """PD + online gravity compensation (eq. 39).

    :param gains: Kp, Kd.

    Terms of the last update: :attr:`e` = theta_p - theta (rad), :attr:`gravity_term` =
    G sin(theta - G sin(q_d) / K) (Nm).
    """

    def __init__(self, gains: OgcGains, stiffness_nm_per_rad: float, gravity_nm: float, target_rad: float) -> None:
        super().__init__(stiffness_nm_per_rad, gravity_nm, target_rad)
        self.gains = gains
        self._offset = gravity_nm * math.sin(target_rad) / stiffness_nm_per_rad

    def update(self, theta_d: float, theta_d_dot: float, theta: float, theta_dot: float, q: float) -> float:
        """Motor torque (Nm). *theta_d*, *theta_d_dot* and *q* are not used (a set-point law)."""
        self.e = self.theta_p - theta
        self.gravity_term = self.g * math.sin(theta - self._offset)
        return self.gains.kp * self.e - self.gains.kd * theta_dot + self.gravity_term


@dataclass(frozen=True)
class NewtonResult:
    """Outcome of :func:`solve_link_equilibrium`."""

    q_bar_rad: float
    iterations: int
    converged: bool


def solve_link_equilibrium(
    theta: float,
    gravity_nm: float,
    stiffness_nm_per_rad: float,
    start_rad: float,
    tolerance_rad: float,
    max_iterations: int,
) -> NewtonResult:
    """Newton-Raphson on ``G sin(qb) - K (theta - qb) = 0`` (the iteration under eq. 40).

    Stops when a step is smaller than *tolerance_rad* (converged) or after *max_iterations* steps.
    """
    g, k = gravity_nm, stiffness_nm_per_rad
    qb = start_rad
    for j in range(1, max_iterations + 1):
        step = (g * math.sin(qb) - k * (theta - qb)) / (g * math.cos(qb) + k)
        qb -= step
        if abs(step) < tolerance_rad:
            return NewtonResult(qb, j, True)
    return NewtonResult(qb, max_iterations, False)


class EscLaw(_Regulator):
    """Energy-shaping control (eq. 40) with a warm-started Newton-Raphson solve.

    :param gains: Kp, Kd, tolerance, iteration cap.
    :raises ValueError: unless K > G (the equilibrium would not be unique).

    Terms of the last update: :attr:`q_bar` (rad), :attr:`iterations` (this tick).
    Counters since :meth:`reset`: :attr:`total_iterations`, :attr:`max_iterations_seen`,
    :attr:`non_converged` (ticks that hit the cap).
    """

    log_columns = ("q_bar_rad", "newton_iterations")

    def __init__(self, gains: EscGains, stiffness_nm_per_rad: float, gravity_nm: float, target_rad: float) -> None:
        super().__init__(stiffness_nm_per_rad, gravity_nm, target_rad)
        if not stiffness_nm_per_rad > abs(gravity_nm):
            raise ValueError(
                f"ESC needs K > G for a unique link equilibrium (K = {stiffness_nm_per_rad}, G = {gravity_nm})"
            )
        self.gains = gains
        self.reset()

    def reset(self) -> None:
        """Forget the warm start and the counters."""
        super().reset()
        self._last: float | None = None
        self.q_bar = 0.0
        self.iterations = 0
        self.total_iterations = 0
        self.max_iterations_seen = 0
        self.non_converged = 0

    def log_row(self) -> tuple[float, ...]:
        return (self.q_bar, float(self.iterations))

    def update(self, theta_d: float, theta_d_dot: float, theta: float, theta_dot: float, q: float) -> float:
        """Motor torque (Nm). *theta_d*, *theta_d_dot* and *q* are not used (a set-point law)."""
        g, k, gains = self.g, self.k, self.gains
        start = self._last if self._last is not None else k * theta / (k + g)
        res = solve_link_equilibrium(theta, g, k, start, gains.tolerance_rad, gains.max_iterations)
        qb = res.q_bar_rad
        self._last = qb
        self.q_bar, self.iterations = qb, res.iterations
        self.total_iterations += res.iterations
        self.max_iterations_seen = max(self.max_iterations_seen, res.iterations)
        if not res.converged:
            self.non_converged += 1
        self.e = self.theta_p - theta
        self.gravity_term = g * math.sin(qb)
        return self.gravity_term - k / (g * math.cos(qb) + k) * gains.kp * (qb - self.q_d) - gains.kd * theta_dot
