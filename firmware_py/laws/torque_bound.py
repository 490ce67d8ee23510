"""The a-priori torque bound of paper B (eq. 4 of Liu et al. 2009), checked before enabling.

From the law (eq. 3) and properties P2-P4 and Q3, every joint's torque obeys::

    |tau_i| <= ||M_i(q)||_M ||qd''||_M + ||C_i(q, qd')||_M ||qd'||_M + ||G_i(q)||_M
               + f_vi |qd_i'|_M + (k_pi + k_di) p                                          (eq. 4)

where ``M_i``, ``C_i`` are rows, ``||.||_M`` a maximum (over every configuration q and every
t >= 0), and ``p = sup |phi|`` (pi/2 for arctan, 1 for tanh). A saturated law whose bound stays
below the drive's limit can never be clamped, whatever the arm does.

Two readings, both rigorous (``[controller.arm2] torque_bound``):

- ``"printed"``: eq. 4 exactly as printed, each factor at its own maximum over t. With the paper's
  trajectory and gains this gives **123.5 Nm for joint 1, above its 120 Nm limit**: the paper's
  statement that its gains satisfy eq. 4 does not hold for the formula as printed (the start-up
  transient of the references raises ``||qd''||_M`` to 15.1 rad/s^2 and ``||qd'||_M`` to 5.0 rad/s).
- ``"pointwise"`` (default): the same inequality evaluated at each instant, then maximised over t,
  ``max_t [ ||M_i||_M ||qd''(t)|| + ||C_i(q, qd'(t))||_M ||qd'(t)|| + f_vi |qd_i'(t)| ]
  + ||G_i||_M + (k_pi + k_di) p``. The maxima of the factors do not occur at the same instant, so
  this is tighter (paper gains: 116.6 Nm and 14.2 Nm for atan) and the paper's gains pass.

The maxima over q are closed-form (:class:`~canrig.firmware_py.models.arm2.Arm2Model`); the maxima over t
are taken on a grid of the control period over ``[0, transient + common period]``, which covers
every value the periodic reference takes (:attr:`~canrig.firmware_py.plan.reference.ArmReference.horizon_s`).
If the joint frequencies are not commensurate, the per-joint maxima are combined instead
(``||v||_M <= sqrt(sum_j max |v_j|^2)``): still a bound, more conservative (mode ``"per-joint"``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

__all__ = ["BoundTerms", "torque_bounds"]

BOUND_MODES = ("pointwise", "printed")


@dataclass(frozen=True)
class BoundTerms:
    """The bound of one joint and its parts (Nm)."""

    joint: int
    mode: str
    inertia_nm: float
    coriolis_nm: float
    gravity_nm: float
    friction_nm: float
    #: ``(k_p + k_d) p``; ``None`` for an unsaturated law.
    feedback_nm: float | None
    #: Instant of the maximum of the time-varying part (``pointwise`` only), s.
    at_s: float | None

    @property
    def model_nm(self) -> float:
        """The feed-forward part: inertia + Coriolis + gravity + friction."""
        return self.inertia_nm + self.coriolis_nm + self.gravity_nm + self.friction_nm

    @property
    def total_nm(self) -> float | None:
        """The bound; ``None`` when the feedback is unbounded (linear law)."""
        return None if self.feedback_nm is None else self.model_nm + self.feedback_nm


def torque_bounds(
    model: Any, reference: Any, feedback_bound_nm: tuple[float, ...] | None, mode: str, step_s: float = 1e-3
) -> tuple[BoundTerms, ...]:
    """Eq. 4 for every joint.

    :param model: the controller's model (``max_mass_row_norm``, ``max_coriolis_row_norm``,
        ``max_gravity``, ``fv``).
    :param reference: ``t -> (qd, qd', qd'')`` with ``horizon_s``, ``transient_s``.
    :param feedback_bound_nm: ``(k_pi + k_di) p`` per joint, ``None`` for the linear law.
    :param mode: ``"pointwise"`` or ``"printed"``.
    :param step_s: time grid (s).
    :raises ValueError: for an unknown mode.
    """
    if mode not in BOUND_MODES:
        raise ValueError(f"unknown bound mode {mode!r} (valid: {', '.join(BOUND_MODES)})")
    n = reference.n
    horizon = reference.horizon_s
    periodic = horizon is not None
    if not periodic:
        horizon = reference.transient_s + max(2.0 * math.pi / w for w in reference.params.omega_rad_s)
        mode = "per-joint"
    m_row = [model.max_mass_row_norm(i) for i in range(n)]
    g_max = [model.max_gravity(i) for i in range(n)]
    fv = model.fv
    a_max = v_max = 0.0
    c_max = [0.0] * n
    vj_max = [0.0] * n
    aj_max = [0.0] * n
    best = [(-1.0, 0.0, 0.0, 0.0, 0.0)] * n  # (value, inertia, coriolis, friction, t)
    steps = math.ceil(horizon / step_s)
    for k in range(steps + 1):
        t = k * step_s
        _qd, v, a = reference(t)
        speed, accel = math.sqrt(sum(x * x for x in v)), math.sqrt(sum(x * x for x in a))
        a_max, v_max = max(a_max, accel), max(v_max, speed)
        for i in range(n):
            c = model.max_coriolis_row_norm(i, v)
            c_max[i] = max(c_max[i], c)
            vj_max[i] = max(vj_max[i], abs(v[i]))
            aj_max[i] = max(aj_max[i], abs(a[i]))
            inertia, coriolis, friction = m_row[i] * accel, c * speed, fv[i] * abs(v[i])
            value = inertia + coriolis + friction
            if value > best[i][0]:
                best[i] = (value, inertia, coriolis, friction, t)
    if mode == "per-joint":
        a_max = math.sqrt(sum(x * x for x in aj_max))
        v_max = math.sqrt(sum(x * x for x in vj_max))
        c_max = [model.max_coriolis_row_norm(i, vj_max) for i in range(n)]
    out = []
    for i in range(n):
        fb = None if feedback_bound_nm is None else feedback_bound_nm[i]
        if mode == "pointwise":
            _v, inertia, coriolis, friction, at = best[i]
            out.append(BoundTerms(i + 1, mode, inertia, coriolis, g_max[i], friction, fb, at))
        else:
            out.append(
                BoundTerms(i + 1, mode, m_row[i] * a_max, c_max[i] * v_max, g_max[i], fv[i] * vj_max[i], fb, None)
            )
    return tuple(out)
