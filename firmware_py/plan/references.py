r"""Reference plug-ins: a class giving the reference at time t, named by ``[run] reference``.

``[run] reference = "./my_ref.py:Sine"`` (a file), ``"mypkg.refs:Sine"`` (a module) or a plain
name registered in the entry-point group ``canrig.references`` (paper B's trajectories are
``paper-b``, registered by canrig's own ``pyproject.toml``). The protocol (:class:`Reference`):

``Params``
    A frozen dataclass or ``None``, bound from ``[controller.reference]`` like every table (errors
    name file, line and key).
``__init__(params, period_s)``
    *period_s*: the control period T (s).
``__call__(t_s)``
    ``(positions, velocities, accelerations)`` at time *t_s* (s): three sequences with one entry
    per joint (rad, rad/s, rad/s^2). Pure: no clock, no random numbers.
``motion_end_s`` (optional)
    The time after which the reference is at rest (s); the metrics then measure settling and the
    residual vibration from there, against the final position. ``None`` or absent: a tracking
    task (the metrics measure the error against the moving reference).

For the arm the reference is each joint's qd. For the SEA it is the **link** reference q_d (one
joint); the motor reference the law tracks is its static equilibrium under the controller's model
(``[controller.sea]``: K, G), as paper A's set point is::

    theta_d  = q_d + G sin(q_d) / K
    theta_d' = q_d' (1 + G cos(q_d) / K)

and a SEA law sees both (:class:`~canrig.firmware_py.laws.protocol.SeaInput`: ``theta_d_rad``, ``q_d_rad``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar, Protocol, runtime_checkable

from canrig.firmware_py.plan.reference import ArmReference, ArmReferenceParams
from canrig.runtime.plugins import PluginError, load

__all__ = ["REFERENCE_GROUP", "PaperB", "Reference", "SeaMotorReference", "load_reference"]

#: The entry-point group of reference names.
REFERENCE_GROUP = "canrig.references"


@runtime_checkable
class Reference(Protocol):
    """A reference: ``t -> (positions, velocities, accelerations)``, one entry per joint."""

    #: The ``[controller.reference]`` table's dataclass, or ``None``.
    Params: ClassVar[type | None]

    def __init__(self, params: Any, period_s: float) -> None: ...

    def __call__(self, t_s: float) -> tuple[Sequence[float], Sequence[float], Sequence[float]]:
        """Positions (rad), velocities (rad/s) and accelerations (rad/s^2) at *t_s* (s)."""
        ...


def load_reference(spec: str) -> type:
    """The reference class *spec* names.

    :raises PluginError: naming the spec (see :func:`canrig.runtime.plugins.load`), or when the
        class is not callable with a time.
    """
    cls = load(spec, REFERENCE_GROUP, kind="reference")
    if not any("__call__" in vars(c) for c in cls.__mro__[:-1]):
        raise PluginError(f"reference {spec!r}: class {cls.__name__} has no __call__(t_s)")
    return cls


class PaperB(ArmReference):
    """``paper-b``: paper B's joint trajectories (section 6 of Liu 2009), ``[controller.reference]``
    (:class:`~canrig.firmware_py.plan.reference.ArmReference`)."""

    Params = ArmReferenceParams
    plants = ("arm2",)
    motion_end_s = None

    def __init__(self, params: ArmReferenceParams, period_s: float) -> None:
        super().__init__(params)


class SeaMotorReference:
    """A link reference q_d(t) seen as the motor reference of the SEA (the module docstring's
    static equilibrium), as a planner: ``t -> (theta_d, theta_d', 0)``.

    :param reference: the link reference (one joint).
    :param stiffness_nm_per_rad: the controller's K (Nm/rad).
    :param gravity_nm: the controller's G (Nm).
    """

    def __init__(self, reference: Any, stiffness_nm_per_rad: float, gravity_nm: float) -> None:
        self.reference = reference
        self.k = stiffness_nm_per_rad
        self.g = gravity_nm
        self.q_d = 0.0
        self.q_d_dot = 0.0

    def __call__(self, t_s: float) -> tuple[float, float, float]:
        pos, vel, _acc = self.reference(t_s)
        q, v = float(pos[0]), float(vel[0])
        self.q_d, self.q_d_dot = q, v
        return q + self.g * math.sin(q) / self.k, v * (1.0 + self.g * math.cos(q) / self.k), 0.0
