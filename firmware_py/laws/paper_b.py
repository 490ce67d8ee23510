"""Paper B's laws (Liu et al. 2009) as registered laws of the two-link arm: ``atan`` (eq. 20),
``tanh`` (eq. 22), ``linear`` (eq. 21).

Each adapts the law protocol's ``update(x)`` (:class:`~canrig.firmware_py.laws.protocol.ArmInput`)
to :class:`~canrig.firmware_py.laws.bounded.BoundedTrackingLaw`: the position error ``e = qd - q``
goes through paper B's pseudo-velocity filter (eq. 2, ``[controller.pseudo_velocity]``), and eq. 3
adds the model feed-forward of ``[controller.arm2]``. The measured ``q_dot_rad_s`` is not used:
paper B's laws see positions only. :attr:`_Bounded.feedback_bound_nm` feeds the a-priori torque
bound of eq. 4 the arm checks before it starts.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

from canrig.firmware_py.estimate import PseudoVelocityFilter, PseudoVelocityParams
from canrig.firmware_py.laws.bounded import AtanGains, BoundedTrackingLaw, LinearGains, TanhGains
from canrig.firmware_py.laws.protocol import ArmInput

__all__ = ["Atan", "Linear", "Tanh"]


class _Bounded:
    plants: ClassVar[tuple[str, ...]] = ("arm2",)
    tables: ClassVar[dict[str, type]]
    kind: ClassVar[str]
    log_columns: tuple[str, ...] = ("xi1_rad_s", "xi2_rad_s", "ff1_nm", "ff2_nm")

    def __init__(self, tables: dict[str, Any], period_s: float, model: Any) -> None:
        n = len(model.torque_limit_nm)
        self.filter = PseudoVelocityFilter(tables["pseudo_velocity"], n, period_s)
        self.law = BoundedTrackingLaw(self.kind, tables[self.kind], model.model())
        self._xi: list[float] = [0.0] * n

    @property
    def feedback_bound_nm(self) -> tuple[float, ...] | None:
        """``(kp_i + kd_i) p`` per joint (``None`` for the linear law): eq. 4's feedback part."""
        return self.law.feedback_bound_nm

    def reset(self) -> None:
        self.filter.reset()
        self.law.reset()
        self._xi = [0.0] * len(self._xi)

    def update(self, x: ArmInput) -> Sequence[float]:
        q, qd = x.q_rad, x.qd_rad
        xi = self._xi = self.filter.update([a - b for a, b in zip(qd, q)])
        return self.law.update(q, qd, x.qd_dot_rad_s, x.qd_ddot_rad_s2, xi)

    def log_row(self) -> tuple[float, ...]:
        return (*self._xi, *self.law.feedforward_nm)


class Atan(_Bounded):
    """``atan``: eq. 20, the paper's law."""

    kind = "atan"
    tables: ClassVar[dict[str, type]] = {"pseudo_velocity": PseudoVelocityParams, "atan": AtanGains}


class Tanh(_Bounded):
    """``tanh``: eq. 22 (Santibanez and Kelly)."""

    kind = "tanh"
    tables: ClassVar[dict[str, type]] = {"pseudo_velocity": PseudoVelocityParams, "tanh": TanhGains}


class Linear(_Bounded):
    """``linear``: eq. 21 (Loria and Ortega), unbounded: the limiter clamps it."""

    kind = "linear"
    tables: ClassVar[dict[str, type]] = {"pseudo_velocity": PseudoVelocityParams, "linear": LinearGains}
