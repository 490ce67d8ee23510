r"""The public law protocol: what a control law of your own provides, and what it is given.

A law is a class, in your own file or package, named wherever canrig names a law (``canrig run
--law``, ``canrig sweep --law``, ``canrig check-law``, the configuration's ``[run] law``):

- ``--law ./my_pd.py:PD``: class ``PD`` of the file ``my_pd.py`` (no package needed);
- ``--law mypkg.laws:PD``: class ``PD`` of the importable module ``mypkg.laws``;
- ``--law pd``: a plain name, registered by an installed package in the entry-point group
  ``canrig.laws`` (its ``pyproject.toml``: ``[project.entry-points."canrig.laws"]`` and
  ``pd = "mypkg.laws:PD"``). The papers' laws (``rise-fir``, ``sgc``, ``atan``, ...) are
  registered the same way, by canrig's own ``pyproject.toml``.

A minimal SEA law, PD on the motor plus the controller's static gravity compensation::

    from dataclasses import dataclass
    import math

    @dataclass(frozen=True)
    class PDParams:
        kp: float = 8.0         #: (Nm/rad)
        kd: float = 1.8         #: (Nm s/rad)
        gravity_nm: float = 6.7 #: G = m g l of the link (Nm)

    class PD:
        Params = PDParams
        plants = ("sea",)

        def __init__(self, params: PDParams, period_s: float) -> None:
            self.p = params

        def reset(self) -> None:
            pass

        def update(self, x: SeaInput) -> float:
            p = self.p
            return (p.kp * (x.theta_d_rad - x.theta_rad) + p.kd * (x.theta_d_dot_rad_s - x.theta_dot_rad_s)
                    + p.gravity_nm * math.sin(x.q_d_rad))

The contract (:class:`SeaLaw`, :class:`ArmLaw`):

``Params``
    A frozen dataclass, or ``None`` for a law without parameters. canrig binds it from the
    configuration table ``[controller.law]`` exactly as it binds its own tables: unknown keys,
    wrong types and a ``ParamError`` raised by its ``__post_init__``
    (:func:`canrig.runtime.configfile.require`) are one-line errors naming file, line and key (exit
    status 2). A field's ``#:`` comment is its documentation; put the unit in its name.
``__init__(params, period_s)``
    *params*: the bound ``Params`` (``None`` without); *period_s*: the control period T (s).
``reset()``
    Back to the state before tick 0 (``canrig check-law`` calls it and runs again).
``update(x)``
    Called once per tick with that tick's input *x* (a read-only :class:`SeaInput` or
    :class:`ArmInput`); returns the torque demand in Nm: one float for the SEA's motor, one per
    joint (a sequence) for the arm.
``plants`` (optional)
    The plant names the law is written for (``("sea",)``); without it any plant of the law's kind.
``log_columns`` and ``log_row()`` (optional)
    Extra ``samples.csv`` columns (names with units) and their values after the last
    :meth:`~SeaLaw.update`, as the papers' laws log their terms (``e1_rad``, ...).

What canrig guarantees around any law (:mod:`canrig.firmware_py.laws.guard`): the limiter clamps
every demand to ``[controller.<plant>] torque_limit_nm`` (a law asking for ten times the limit
sends the limit, counted in ``limit_hits``); the plausibility checks and every watchdog apply
unchanged; an exception, a NaN or an infinity from ``update()`` is a safe stop (zero torque,
drives disabled) with a fault naming the law, the tick and the exception (``canrig run`` exit
status 1). The time the application takes per tick (decode to limited command, the law included)
is in ``metrics.json`` (``law_compute.compute_us``: p50, p99, max), measured by the loop around the
application on the ``perf_counter`` clock; a real-time run warns when its p99 exceeds a quarter
of the period.

A law must not read the wall clock or draw unseeded random numbers (the trace would not replay):
``canrig check-law SPEC --plant P`` runs it twice and after ``reset()`` and says whether it is
deterministic, reads the wall clock or draws unseeded random numbers.

The SEA's reference
    For the SEA, ``theta_d_rad`` and ``theta_d_dot_rad_s`` come from the planner ``[run] planner``:
    ``fir`` (default: paper A's base trajectory through the FIR-DF shaper), ``zvdd`` (through the
    ZVDD shaper), ``step`` (the bare base trajectory), ``none`` (a set point: the static motor
    equilibrium of the target, ``theta_f = q_d + G sin(q_d) / K`` with the controller's model of
    ``[controller.sea]``), or from a reference plug-in ``[run] reference`` (a link reference; the
    motor reference is its static equilibrium, see :mod:`canrig.firmware_py.plan.references`).
    ``q_d_rad`` is the link's reference (the target, for a planner).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar, NamedTuple, Protocol, runtime_checkable

__all__ = ["ArmInput", "ArmLaw", "Law", "SeaInput", "SeaLaw"]


class SeaInput(NamedTuple):
    """What a SEA law sees at one tick (read-only). Motor side ``theta``, link side ``q``.

    Velocities are backward differences of the encoder positions over the periods since the last
    accepted sample; references are exact.
    """

    #: Nominal time of the tick, k T (s).
    t_s: float
    #: Motor position theta, from the motor encoder (rad).
    theta_rad: float
    #: Motor velocity theta' (rad/s), backward difference.
    theta_dot_rad_s: float
    #: Link position q, from the link encoder (rad).
    q_rad: float
    #: Link velocity q' (rad/s), backward difference.
    q_dot_rad_s: float
    #: Motor reference theta_d from the planner or the reference (rad).
    theta_d_rad: float
    #: Its exact derivative theta_d' (rad/s).
    theta_d_dot_rad_s: float
    #: Link reference q_d: the target for a planner, the reference plug-in's position otherwise (rad).
    q_d_rad: float = 0.0
    #: Its exact derivative q_d' (rad/s); 0 for a planner's set point.
    q_d_dot_rad_s: float = 0.0


class ArmInput(NamedTuple):
    """What an arm law sees at one tick (read-only): tuples with one entry per joint.

    Only joint positions are measured; ``q_dot_rad_s`` is their backward difference.
    """

    #: Nominal time of the tick, k T (s).
    t_s: float
    #: Joint positions q (rad).
    q_rad: tuple[float, ...]
    #: Joint velocities q' (rad/s), backward differences of q.
    q_dot_rad_s: tuple[float, ...]
    #: Reference positions qd (rad).
    qd_rad: tuple[float, ...]
    #: Reference velocities qd' (rad/s), exact.
    qd_dot_rad_s: tuple[float, ...]
    #: Reference accelerations qd'' (rad/s^2), exact.
    qd_ddot_rad_s2: tuple[float, ...]


@runtime_checkable
class SeaLaw(Protocol):
    """A law for the SEA: one motor torque per tick (Nm). See the module docstring."""

    #: The ``[controller.law]`` table's dataclass, or ``None``.
    Params: ClassVar[type | None]

    def __init__(self, params: Any, period_s: float) -> None: ...

    def reset(self) -> None:
        """Back to the state before tick 0."""

    def update(self, x: SeaInput) -> float:
        """The motor torque demand for this tick (Nm)."""
        ...


@runtime_checkable
class ArmLaw(Protocol):
    """A law for the arm: one torque per joint per tick (Nm). See the module docstring."""

    #: The ``[controller.law]`` table's dataclass, or ``None``.
    Params: ClassVar[type | None]

    def __init__(self, params: Any, period_s: float) -> None: ...

    def reset(self) -> None:
        """Back to the state before tick 0."""

    def update(self, x: ArmInput) -> Sequence[float]:
        """The torque demand of every joint for this tick (Nm), in joint order."""
        ...


#: Either kind of law.
Law = SeaLaw | ArmLaw
