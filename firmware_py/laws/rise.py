"""RISE tracking law for the SEA motor (eqs. 19-20 of Yin et al. 2018)::

    e1 = theta_d - theta,     e2 = e1' + l1 e1                                     (eq. 19)
    tau_m = tau1 + K (theta - q)
    tau1  = (l2 + 1) e2(t) - (l2 + 1) e2(0)
            + integral_0^t [ (l2 + 1) alpha e2 + beta sgn(e2) ] dxi               (eq. 20)

Stability needs alpha > 1/2 and l1 > 1/2 (eq. 32); l2 and beta must be positive and large enough
for the region of attraction and the disturbance bound (eq. 32). Paper values: l1 = 5, l2 = 10,
alpha = 5, beta = 10.

Discretisation (ours; the paper gives the continuous law): ``e1'`` uses the planner's exact
``theta_d'`` and the backward-difference ``theta'``; the integral is a left Riemann sum at the
fixed period T, ``I_k = I_{k-1} + T f(e2_{k-1})`` with ``I_0 = 0``, so ``tau1(0) = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

from canrig.runtime.configfile import require

__all__ = ["RiseGains", "RiseLaw"]


@dataclass(frozen=True)
class RiseGains:
    """Table ``[controller.rise]``: the paper's symbols."""

    #: lambda_1 of e2 = e1' + l1 e1 (1/s); eq. 32 needs > 1/2.
    l1: float = 5.0
    #: lambda_2: the law's gain (l2 + 1) on e2 (Nm s/rad); eq. 32 needs > 0.
    l2: float = 10.0
    #: alpha: integral gain (l2 + 1) alpha on e2 (1/s); eq. 32 needs > 1/2.
    alpha: float = 5.0
    #: beta: gain of the integrated sgn(e2) term (Nm/s); eq. 32 needs > 0.
    beta: float = 10.0

    def __post_init__(self) -> None:
        require(self.l1 > 0.5, "l1", self.l1, "must be > 1/2 (eq. 32 of Yin 2018)")
        require(self.alpha > 0.5, "alpha", self.alpha, "must be > 1/2 (eq. 32 of Yin 2018)")
        require(self.l2 > 0, "l2", self.l2, "must be > 0 (eq. 32 of Yin 2018)")
        require(self.beta > 0, "beta", self.beta, "must be > 0 (eq. 32 of Yin 2018)")


def _sgn(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


class RiseLaw:
    """The RISE law with its integral state.

    :param gains: l1, l2, alpha, beta.
    :param stiffness_nm_per_rad: the controller's model of K (Nm/rad).
    :param period_s: control period T (s).

    Terms of the last update, for logging: :attr:`e1`, :attr:`e2`, :attr:`integral`,
    :attr:`tau1`, :attr:`spring_nm`.
    """

    #: Names of :meth:`log_row`'s values (columns of ``samples.csv``).
    log_columns: tuple[str, ...] = ("e1_rad", "e2_rad_s")

    def __init__(self, gains: RiseGains, stiffness_nm_per_rad: float, period_s: float) -> None:
        self.gains = gains
        self.k = stiffness_nm_per_rad
        self.period_s = period_s
        self._kp = gains.l2 + 1.0
        self.reset()

    def reset(self) -> None:
        """Back to t = 0: no integral, e2(0) taken at the next update."""
        self._e2_0: float | None = None
        self.integral = 0.0
        self.e1 = self.e2 = self.tau1 = self.spring_nm = 0.0

    def log_row(self) -> tuple[float, ...]:
        """Values of :attr:`log_columns` after the last update."""
        return (self.e1, self.e2)

    def update(self, theta_d: float, theta_d_dot: float, theta: float, theta_dot: float, q: float) -> float:
        """Motor torque demand (Nm) for this tick.

        :param theta_d: desired motor position (rad); *theta_d_dot* its exact derivative (rad/s).
        :param theta: measured motor position (rad); *theta_dot* its estimate (rad/s).
        :param q: measured link position (rad).
        """
        g = self.gains
        e1 = theta_d - theta
        e2 = (theta_d_dot - theta_dot) + g.l1 * e1
        if self._e2_0 is None:
            self._e2_0 = e2
        tau1 = self._kp * (e2 - self._e2_0) + self.integral
        self.integral += self.period_s * (self._kp * g.alpha * e2 + g.beta * _sgn(e2))
        spring = self.k * (theta - q)
        self.e1, self.e2, self.tau1, self.spring_nm = e1, e2, tau1, spring
        return tau1 + spring
