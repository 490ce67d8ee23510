"""The controller's model of the two-link arm (paper B, section 6 of Liu et al. 2009).

    M(q) q'' + C(q, q') q' + G(q) + Fv q' = tau                                (eq. 1)

    M = [[a + 2 b cos q2, c + b cos q2], [c + b cos q2, c]]
    C = [[-b q2' sin q2, -b (q1' + q2') sin q2], [b q1' sin q2, 0]]
    G = [g1 sin q1 + g2 sin(q1 + q2), g2 sin(q1 + q2)],    Fv = diag(f1, f2)

Paper values a = 3.3, b = 0.12, c = 0.11 kg m^2, g1 = 48.02, g2 = 1.96 Nm, f1 = 2.5, f2 = 0.2
Nm s/rad. This is what a real controller carries: its own parameters (table ``[controller.arm2]``),
separate from the rig's physics, so the two can be set apart to study model mismatch.

It also gives the maxima over every configuration q that the a-priori torque bound of eq. 4 needs
(properties P2-P4), in closed form:

- ``max_q ||M_i(q)||``: ``|M_1|^2`` and ``|M_2|^2`` are convex quadratics in cos q2, so the maximum is
  at cos q2 = +/-1;
- ``max_q ||C_i(q, v)||`` for a velocity v: ``b sqrt(v2^2 + (v1 + v2)^2)`` (row 1) and ``b |v1|``
  (row 2), at sin q2 = +/-1;
- ``max_q |G_i(q)|``: ``g1 + g2`` (q1 = pi/2, q2 = 0) and ``g2``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = ["Arm2Model"]


class Arm2Model:
    """Two-link rigid arm dynamics (controller side). Pure.

    :param base_inertia_kg_m2: a.
    :param coupling_inertia_kg_m2: b.
    :param distal_inertia_kg_m2: c.
    :param gravity_nm: (g1, g2).
    :param viscous_nm_s_per_rad: (f1, f2).
    """

    n = 2

    def __init__(
        self,
        base_inertia_kg_m2: float,
        coupling_inertia_kg_m2: float,
        distal_inertia_kg_m2: float,
        gravity_nm: Sequence[float],
        viscous_nm_s_per_rad: Sequence[float],
    ) -> None:
        self.a, self.b, self.c = base_inertia_kg_m2, coupling_inertia_kg_m2, distal_inertia_kg_m2
        self.g1, self.g2 = float(gravity_nm[0]), float(gravity_nm[1])
        self.fv = (float(viscous_nm_s_per_rad[0]), float(viscous_nm_s_per_rad[1]))

    # -- the matrices ----------------------------------------------------------------------
    def mass_matrix(self, q: Sequence[float]) -> tuple[tuple[float, float], tuple[float, float]]:
        """``M(q)`` (kg m^2)."""
        cb = self.b * math.cos(q[1])
        m12 = self.c + cb
        return ((self.a + 2.0 * cb, m12), (m12, self.c))

    def coriolis_matrix(
        self, q: Sequence[float], v: Sequence[float]
    ) -> tuple[tuple[float, float], tuple[float, float]]:
        """``C(q, v)`` (Nm s/rad); linear in v (property P3)."""
        bs = self.b * math.sin(q[1])
        return ((-bs * v[1], -bs * (v[0] + v[1])), (bs * v[0], 0.0))

    def gravity(self, q: Sequence[float]) -> tuple[float, float]:
        """``G(q)`` (Nm)."""
        s12 = self.g2 * math.sin(q[0] + q[1])
        return (self.g1 * math.sin(q[0]) + s12, s12)

    def feedforward(
        self, q: Sequence[float], qd: Sequence[float], qd_dot: Sequence[float], qd_ddot: Sequence[float]
    ) -> tuple[float, float]:
        """``M(q) qd'' + C(q, qd') qd' + G(q) + Fv qd'`` (Nm): the model part of eqs. 20-22.

        *qd* is not used by this model (the desired position enters only through the feedback
        terms); it is in the signature so every model has the same one.
        """
        (m11, m12), (_m21, m22) = self.mass_matrix(q)
        (c11, c12), (c21, _c22) = self.coriolis_matrix(q, qd_dot)
        g1, g2 = self.gravity(q)
        v1, v2 = qd_dot[0], qd_dot[1]
        a1, a2 = qd_ddot[0], qd_ddot[1]
        return (
            m11 * a1 + m12 * a2 + c11 * v1 + c12 * v2 + g1 + self.fv[0] * v1,
            m12 * a1 + m22 * a2 + c21 * v1 + g2 + self.fv[1] * v2,
        )

    # -- maxima over q (eq. 4 of Liu 2009) -------------------------------------------------
    def max_mass_row_norm(self, i: int) -> float:
        """``max_q ||M_i(q)||`` (kg m^2)."""
        rows = [self.mass_matrix((0.0, q2))[i] for q2 in (0.0, math.pi)]
        return max(math.hypot(*r) for r in rows)

    def max_coriolis_row_norm(self, i: int, v: Sequence[float]) -> float:
        """``max_q ||C_i(q, v)||`` (Nm s/rad) for the velocity *v*."""
        if i == 0:
            return abs(self.b) * math.hypot(v[1], v[0] + v[1])
        return abs(self.b) * abs(v[0])

    def max_gravity(self, i: int) -> float:
        """``max_q |G_i(q)|`` (Nm)."""
        return abs(self.g1) + abs(self.g2) if i == 0 else abs(self.g2)
