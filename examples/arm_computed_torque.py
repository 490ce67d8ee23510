"""A computed-torque law for the two-link arm, as a user writes one.

The law cancels the arm's dynamics with its own model and imposes a linear error dynamics on each
joint, e'' + kd e' + kp e = 0 with e = qd - q::

    tau = M(q) (qd'' + kd (qd' - q') + kp (qd - q)) + C(q, q') q' + G(q) + Fv q'

with paper B's model of the arm (Liu et al. 2009, section 6)::

    M = [[a + 2 b cos q2, c + b cos q2], [c + b cos q2, c]]
    C = [[-b q2' sin q2, -b (q1' + q2') sin q2], [b q1' sin q2, 0]]
    G = [g1 sin q1 + g2 sin(q1 + q2), g2 sin(q1 + q2)],    Fv = diag(f1, f2)

The model's parameters are part of the law's table, so a model mismatch is a configuration away.
Unlike paper B's bounded laws, computed torque has no a-priori bound: a large initial error asks
for a large torque, which the limiter clamps to each drive's limit (counted as limit ticks).

Run it::

    canrig run --config examples/arm_computed_torque.toml \
        --law ./examples/arm_computed_torque.py:ComputedTorque
    canrig compare --plant arm2 --law atan --law ./examples/arm_computed_torque.py:ComputedTorque --out runs/cmp
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from canrig.firmware_py.laws.protocol import ArmInput, ArmLaw
from canrig.runtime.configfile import require


@dataclass(frozen=True)
class ComputedTorqueParams:
    """Table ``[controller.law]`` of :class:`ComputedTorque`: gains and the law's model of the arm."""

    #: Proportional gain kp = wn^2, the same for both joints (1/s^2).
    kp_per_s2: float = 400.0
    #: Derivative gain kd = 2 zeta wn, the same for both joints (1/s).
    kd_per_s: float = 40.0
    #: a: M11 = a + 2 b cos q2 (kg m^2).
    a_kg_m2: float = 3.3
    #: b: the cos q2 coupling of M and the Coriolis terms (kg m^2).
    b_kg_m2: float = 0.12
    #: c: M22 = c, M12 = c + b cos q2 (kg m^2).
    c_kg_m2: float = 0.11
    #: g1 of G1 = g1 sin q1 + g2 sin(q1 + q2) (Nm).
    g1_nm: float = 48.02
    #: g2 of G2 = g2 sin(q1 + q2) (Nm).
    g2_nm: float = 1.96
    #: Viscous friction of joint 1 (Nm s/rad).
    f1_nm_s_per_rad: float = 2.5
    #: Viscous friction of joint 2 (Nm s/rad).
    f2_nm_s_per_rad: float = 0.2

    def __post_init__(self) -> None:
        require(self.kp_per_s2 > 0, "kp_per_s2", self.kp_per_s2, "must be > 0")
        require(self.kd_per_s > 0, "kd_per_s", self.kd_per_s, "must be > 0")
        require(self.a_kg_m2 > 0 and self.c_kg_m2 > 0, "a_kg_m2", self.a_kg_m2, "a and c must be > 0")


class ComputedTorque:
    """Computed torque (inverse dynamics plus PD on the tracking error); see the module docstring."""

    # annotated as the protocol declares it (a class variable), so mypy can check the class against it
    Params: ClassVar[type | None] = ComputedTorqueParams
    plants = ("arm2",)
    #: Extra samples.csv columns: the commanded acceleration of each joint.
    log_columns = ("v1_rad_s2", "v2_rad_s2")

    def __init__(self, params: ComputedTorqueParams, period_s: float) -> None:
        self.p = params
        self.period_s = period_s
        self.reset()

    def reset(self) -> None:
        """No state to forget but the logged terms."""
        self._v = (0.0, 0.0)

    def update(self, x: ArmInput) -> tuple[float, float]:
        """The torques of joints 1 and 2 for this tick (Nm)."""
        p = self.p
        q1, q2 = x.q_rad
        w1, w2 = x.q_dot_rad_s
        v1, v2 = (
            x.qd_ddot_rad_s2[i]
            + p.kd_per_s * (x.qd_dot_rad_s[i] - x.q_dot_rad_s[i])
            + p.kp_per_s2 * (x.qd_rad[i] - x.q_rad[i])
            for i in (0, 1)
        )
        self._v = (v1, v2)
        cb, sb = p.b_kg_m2 * math.cos(q2), p.b_kg_m2 * math.sin(q2)
        m11, m12, m22 = p.a_kg_m2 + 2.0 * cb, p.c_kg_m2 + cb, p.c_kg_m2
        s12 = p.g2_nm * math.sin(q1 + q2)
        tau1 = (
            m11 * v1
            + m12 * v2
            - sb * w2 * w1
            - sb * (w1 + w2) * w2
            + p.g1_nm * math.sin(q1)
            + s12
            + p.f1_nm_s_per_rad * w1
        )
        tau2 = m12 * v1 + m22 * v2 + sb * w1 * w1 + s12 + p.f2_nm_s_per_rad * w2
        return (tau1, tau2)

    def log_row(self) -> tuple[float, ...]:
        """The values of :attr:`log_columns` after the last :meth:`update`."""
        return self._v


#: mypy checks the class against the law protocol (make lint)
_PROTOCOL: type[ArmLaw] = ComputedTorque
