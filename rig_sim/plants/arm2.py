"""Two-link arm (paper B, section 6 of Liu et al. 2009; :ref:`design-arm-plant`).

    M(q) q'' + C(q, q') q' + G(q) + Fv q' = tau                                (eq. 1)

    M = [[a + 2 b cos q2, c + b cos q2], [c + b cos q2, c]]
    C = [[-b q2' sin q2, -b (q1' + q2') sin q2], [b q1' sin q2, 0]]
    G = [g1 sin q1 + g2 sin(q1 + q2), g2 sin(q1 + q2)]
    Fv = diag(f1, f2)

with the paper's a = 3.3, b = 0.12, c = 0.11 kg m^2, g1 = 48.02, g2 = 1.96 Nm, f1 = 2.5,
f2 = 0.2 Nm s/rad (so M11 = 3.3 + 0.24 cos q2, M12 = 0.11 + 0.12 cos q2, M22 = 0.11). This
parametrisation is the standard planar two-link one, so M' = C + C^T (property P1) holds by
construction and the potential is ``P(q) = -g1 cos q1 - g2 cos(q1 + q2)`` (``G = dP/dq``).

State ``x = [q1, q2, q1', q2']`` (rad, rad/s), input ``u = [tau1, tau2]`` (Nm). One drive per
joint (nodes 1 and 2), each with a 17-bit single-turn absolute encoder (131 072 counts/turn)
reported in ``JOINT_POSITION_n``; the drives clamp to 120 Nm and 20 Nm.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from canrig.rig_sim.encoders import AbsoluteEncoder
from canrig.runtime.configfile import require

__all__ = ["Arm2Params", "Arm2Plant"]


@dataclass(frozen=True)
class Arm2Params:
    """Physical parameters of the two-link arm (table ``[rig.arm2]``; defaults: paper B)."""

    #: Fields scaled by ``rig.param_spread`` (model uncertainty).
    UNCERTAIN: ClassVar[tuple[str, ...]] = (
        "base_inertia_kg_m2",
        "coupling_inertia_kg_m2",
        "distal_inertia_kg_m2",
        "gravity_1_nm",
        "gravity_2_nm",
        "viscous_1_nm_s_per_rad",
        "viscous_2_nm_s_per_rad",
    )

    #: a: M11 = a + 2 b cos q2 (kg m^2).
    base_inertia_kg_m2: float = 3.3
    #: b: the cos q2 coupling of M and the Coriolis/centrifugal terms (kg m^2).
    coupling_inertia_kg_m2: float = 0.12
    #: c: M22 = c, M12 = c + b cos q2 (kg m^2).
    distal_inertia_kg_m2: float = 0.11
    #: g1: G1 = g1 sin q1 + g2 sin(q1 + q2) (Nm).
    gravity_1_nm: float = 48.02
    #: g2: G2 = g2 sin(q1 + q2) (Nm).
    gravity_2_nm: float = 1.96
    #: f1, viscous friction of joint 1 (Nm s/rad).
    viscous_1_nm_s_per_rad: float = 2.5
    #: f2, viscous friction of joint 2 (Nm s/rad).
    viscous_2_nm_s_per_rad: float = 0.2
    #: Joint encoders, counts per turn (17 bit).
    counts_per_rev: int = 131_072
    #: Peak torque of drive 1 (Nm).
    peak_torque_1_nm: float = 120.0
    #: Peak torque of drive 2 (Nm).
    peak_torque_2_nm: float = 20.0

    def __post_init__(self) -> None:
        for key in ("base_inertia_kg_m2", "distal_inertia_kg_m2", "peak_torque_1_nm", "peak_torque_2_nm"):
            v = getattr(self, key)
            require(v > 0, key, v, "must be > 0")
        for key in (
            "coupling_inertia_kg_m2",
            "gravity_1_nm",
            "gravity_2_nm",
            "viscous_1_nm_s_per_rad",
            "viscous_2_nm_s_per_rad",
        ):
            v = getattr(self, key)
            require(v >= 0, key, v, "must be >= 0")
        a, b, c = self.base_inertia_kg_m2, self.coupling_inertia_kg_m2, self.distal_inertia_kg_m2
        # det M = (a + 2 b cos)c - (c + b cos)^2 must stay > 0 for cos = +/-1
        worst = min((a + 2 * b * s) * c - (c + b * s) ** 2 for s in (-1.0, 1.0))
        require(
            worst > 0,
            "base_inertia_kg_m2",
            a,
            f"M(q) must be positive definite for every q2 (min det = {worst:.4g} with b = {b}, c = {c})",
        )
        require(
            0 < self.counts_per_rev <= 1 << 24,
            "counts_per_rev",
            self.counts_per_rev,
            "must be in (0, 16777216] (24-bit position in JOINT_POSITION_n)",
        )


class Arm2Plant:
    """The two-link arm as an ODE, with its encoders. Pure: no I/O, no clock."""

    name = "arm2"
    #: The parameters (table ``[rig.arm2]``).
    Params = Arm2Params
    node_ids: tuple[int, ...] = (1, 2)
    feedback_role = "joint_position"
    #: Largest RK4 step by default (s): the arm is smooth; at 1 kHz 1 to 40 sub-steps give the
    #: same encoder counts (identical traces); 0.5 ms (2 sub-steps) keeps a margin.
    max_step_s = 5e-4

    def __init__(self, params: Arm2Params | None = None) -> None:
        self.params = p = params or Arm2Params()
        self._a, self._b, self._c = p.base_inertia_kg_m2, p.coupling_inertia_kg_m2, p.distal_inertia_kg_m2
        self._g1, self._g2 = p.gravity_1_nm, p.gravity_2_nm
        self._f1, self._f2 = p.viscous_1_nm_s_per_rad, p.viscous_2_nm_s_per_rad
        self.encoders = ((AbsoluteEncoder(p.counts_per_rev),), (AbsoluteEncoder(p.counts_per_rev),))
        self.peak_torque_nm: tuple[float, ...] = (p.peak_torque_1_nm, p.peak_torque_2_nm)

    def initial_state(self) -> list[float]:
        """At rest at q = 0 (:ref:`timing-startup`)."""
        return [0.0, 0.0, 0.0, 0.0]

    def mass_matrix(self, q2: float) -> tuple[float, float, float]:
        """``(M11, M12, M22)`` (kg m^2)."""
        cb = self._b * math.cos(q2)
        return self._a + 2.0 * cb, self._c + cb, self._c

    def coriolis_matrix(self, q2: float, v1: float, v2: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """``C(q, q')`` (Nm s/rad)."""
        bs = self._b * math.sin(q2)
        return ((-bs * v2, -bs * (v1 + v2)), (bs * v1, 0.0))

    def gravity(self, q1: float, q2: float) -> tuple[float, float]:
        """``G(q)`` (Nm)."""
        s12 = self._g2 * math.sin(q1 + q2)
        return self._g1 * math.sin(q1) + s12, s12

    def derivatives(self, t: float, x: Sequence[float], u: Sequence[float]) -> list[float]:
        """State derivative ``[q1', q2', q1'', q2'']`` for torques ``u`` (Nm)."""
        q1, q2, v1, v2 = x[0], x[1], x[2], x[3]
        m11, m12, m22 = self.mass_matrix(q2)
        bs = self._b * math.sin(q2)
        s12 = self._g2 * math.sin(q1 + q2)
        # r = tau - C q' - G - Fv q'
        r1 = u[0] + bs * v2 * v1 + bs * (v1 + v2) * v2 - self._g1 * math.sin(q1) - s12 - self._f1 * v1
        r2 = u[1] - bs * v1 * v1 - s12 - self._f2 * v2
        det = m11 * m22 - m12 * m12
        return [v1, v2, (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det]

    def sensor_angles(self, x: Sequence[float]) -> tuple[tuple[float, ...], ...]:
        """Angles each node's encoder sees: node 1 -> (q1,), node 2 -> (q2,)."""
        return ((x[0],), (x[1],))

    def energy(self, x: Sequence[float]) -> float:
        """``q'^T M q' / 2 + P(q)`` (J), ``P = g1 (1 - cos q1) + g2 (1 - cos(q1 + q2))``; constant when
        Fv = 0 and tau = 0."""
        q1, q2, v1, v2 = x[0], x[1], x[2], x[3]
        m11, m12, m22 = self.mass_matrix(q2)
        kinetic = 0.5 * (m11 * v1 * v1 + 2.0 * m12 * v1 * v2 + m22 * v2 * v2)
        return kinetic + self._g1 * (1.0 - math.cos(q1)) + self._g2 * (1.0 - math.cos(q1 + q2))

    def advance(self, x: Sequence[float], u: Sequence[float], dt: float, substeps: int) -> list[float]:
        """RK4 over *dt* in *substeps* steps with *u* held: the same arithmetic as
        :func:`canrig.rig_sim.integrate.integrate` on :meth:`derivatives`, on scalars (several times faster)."""
        a, b, c, g1, g2, f1, f2 = self._a, self._b, self._c, self._g1, self._g2, self._f1, self._f2
        sin, cos = math.sin, math.cos
        u1, u2 = u[0], u[1]

        def acc(q1: float, q2: float, v1: float, v2: float) -> tuple[float, float]:
            cb = b * cos(q2)
            m11, m12, m22 = a + 2.0 * cb, c + cb, c
            bs = b * sin(q2)
            s12 = g2 * sin(q1 + q2)
            r1 = u1 + bs * v2 * v1 + bs * (v1 + v2) * v2 - g1 * sin(q1) - s12 - f1 * v1
            r2 = u2 - bs * v1 * v1 - s12 - f2 * v2
            det = m11 * m22 - m12 * m12
            return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det

        h = dt / substeps
        hh, h6 = 0.5 * h, h / 6.0
        q1, q2, v1, v2 = x[0], x[1], x[2], x[3]
        for _ in range(substeps):
            a1, b1 = acc(q1, q2, v1, v2)
            p1, p2, w1, w2 = q1 + hh * v1, q2 + hh * v2, v1 + hh * a1, v2 + hh * b1
            a2, b2 = acc(p1, p2, w1, w2)
            r1, r2, y1, y2 = q1 + hh * w1, q2 + hh * w2, v1 + hh * a2, v2 + hh * b2
            a3, b3 = acc(r1, r2, y1, y2)
            s1, s2, z1, z2 = q1 + h * y1, q2 + h * y2, v1 + h * a3, v2 + h * b3
            a4, b4 = acc(s1, s2, z1, z2)
            q1, q2, v1, v2 = (
                q1 + h6 * (v1 + 2.0 * w1 + 2.0 * y1 + z1),
                q2 + h6 * (v2 + 2.0 * w2 + 2.0 * y2 + z2),
                v1 + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
                v2 + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
            )
        return [q1, q2, v1, v2]


if TYPE_CHECKING:  # mypy checks the class against the plant protocol
    from canrig.rig_sim.plants.protocol import Plant

    _PLANT: type[Plant] = Arm2Plant
