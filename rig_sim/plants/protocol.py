"""The plant protocol: what a plant gives the rig, whether it is canrig's own or a plug-in.

canrig's ``sea`` and ``arm2`` satisfy it, and so does any class named by ``canrig rig --plant
FILE.py:CLASS`` (or ``module:CLASS``, or a name in the entry-point group ``canrig.plants``). The rig
integrates the plant (:class:`~canrig.rig_sim.world.PlantWorld`: RK4, the torques held over each
SYNC period) and serves it through the same virtual drives as its own (object dictionary, PDOs,
watchdogs), in-process and as a process. The plant is pure physics: no I/O, no clock, no random
numbers (the rig adds the encoder noise from its seeded RNG).

Contract (the class attributes are read before the plant is built):

- ``Params``: a frozen dataclass of the plant's parameters (units in field names, one ``#:``
  comment each), or ``None``. The rig binds it from the table ``[rig.plant]`` (or
  ``[rig.<NAME>]`` for a plant registered as NAME), validated like every other table: an
  unknown key or a bad value is one line naming file, line and key; ``__post_init__`` checks with
  :func:`canrig.runtime.configfile.require`. An optional ``UNCERTAIN`` class variable names the
  fields ``rig.param_spread`` scales.
- ``node_ids``: the drive nodes the plant needs, one torque input each, in input order: the
  drives of the bus layout its feedback role uses ((1,) for ``encoders``, (1, 2) for
  ``joint_position``).
- ``feedback_role``: what every drive of the plant reports, one of :data:`FEEDBACK_ROLES`:
  ``"encoders"`` (``ENCODERS_n``, the SEA's frame: a motor encoder, 32-bit multi-turn, and
  optionally a load encoder, 16-bit single-turn; a drive with one encoder reports load 0) or
  ``"joint_position"`` (``JOINT_POSITION_n``, the arm's frame: one 24-bit single-turn encoder).
  The controller side uses the same frames and nodes as for the plant whose bus layout that is
  (:data:`canrig.dbc.canopen.FEEDBACK_LAYOUTS`); it never imports the plant.
- ``max_step_s``: the largest RK4 step that is accurate for this plant (s); ``rig.substeps = 0``
  takes the fewest sub-steps per SYNC period that keep the step at or below it.
- ``__init__(params)``: the plant for a ``Params`` instance (``None`` when ``Params`` is None). It
  sets ``encoders`` (per node, a tuple of encoders, motor first:
  :class:`~canrig.rig_sim.encoders.IncrementalEncoder`, :class:`~canrig.rig_sim.encoders.AbsoluteEncoder`
  or anything with ``counts_per_rev`` and ``counts(angle_rad, noise_counts, rng)``) and
  ``peak_torque_nm`` (per node, the drive's clamp, Nm > 0).
- ``initial_state() -> list[float]``: the state at power-on (the plant's own units).
- ``derivatives(t, x, torques) -> list[float]``: dx/dt at time *t* (s) for state *x* and the drives'
  torques (Nm, one per node, held over the step).
- ``sensor_angles(x) -> tuple[tuple[float, ...], ...]``: per node, the angle each of its encoders
  sees (rad, in the units of that encoder's ``counts_per_rev``), in the order of ``encoders``.
- optional ``advance(x, torques, dt, substeps) -> list[float]``: the plant's own integration over
  *dt* in *substeps* steps (for speed); without it the rig uses
  :func:`~canrig.rig_sim.integrate.integrate` on ``derivatives``.

:func:`canrig.rig_sim.plants.make_plant` checks a loaded class against this contract and names the
first member that is missing or wrong.
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from typing import Any, Protocol

from canrig.dbc.canopen import FEEDBACK_LAYOUTS

__all__ = ["CLASS_MEMBERS", "FEEDBACK_LAYOUTS", "FEEDBACK_ROLES", "Encoder", "Plant"]

#: What a plant's drives can report: the DBC's feedback frame roles.
FEEDBACK_ROLES = tuple(FEEDBACK_LAYOUTS)
#: Members every plant class has (checked when it is loaded, in this order).
CLASS_MEMBERS = ("Params", "node_ids", "feedback_role", "max_step_s", "initial_state", "derivatives", "sensor_angles")


class Encoder(Protocol):
    """An encoder: quantises an angle to the counts its frame reports."""

    counts_per_rev: int

    def counts(self, angle_rad: float, noise_counts: float = 0.0, rng: random.Random | None = None) -> int:
        """Counts for *angle_rad* (with Gaussian noise of *noise_counts* from *rng*, if given)."""
        ...


class Plant(Protocol):
    """A plant the rig can simulate (see the module docstring for the contract).

    The members written as properties here are plain attributes of a plant: ``Params``,
    ``node_ids``, ``feedback_role`` and ``max_step_s`` of its class (read before it is built),
    ``encoders`` and ``peak_torque_nm`` of the instance (set by ``__init__``).
    """

    @property
    def Params(self) -> type[Any] | None:
        """Parameter dataclass (the ``[rig.plant]`` table), or None."""
        ...

    @property
    def node_ids(self) -> tuple[int, ...]:
        """Drive nodes, one torque input each, in input order."""
        ...

    @property
    def feedback_role(self) -> str:
        """``"encoders"`` or ``"joint_position"``: the frame every drive of the plant reports in."""
        ...

    @property
    def max_step_s(self) -> float:
        """Largest accurate RK4 step (s)."""
        ...

    @property
    def encoders(self) -> tuple[tuple[Encoder, ...], ...]:
        """Per node: its encoders, motor first."""
        ...

    @property
    def peak_torque_nm(self) -> tuple[float, ...]:
        """Per node: the drive's peak torque (Nm)."""
        ...

    def __init__(self, params: Any) -> None: ...

    def initial_state(self) -> list[float]:
        """The state at power-on."""
        ...

    def derivatives(self, t: float, x: Sequence[float], torques: Sequence[float]) -> Sequence[float]:
        """dx/dt at time *t* (s) for state *x* and drive torques *torques* (Nm, one per node)."""
        ...

    def sensor_angles(self, x: Sequence[float]) -> tuple[tuple[float, ...], ...]:
        """Per node, the angle (rad) each of its encoders sees in state *x*."""
        ...
