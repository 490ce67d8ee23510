"""What the loop needs from a controller application (one per plant family)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

from firmware_py.limit import TorqueLimiter

__all__ = ["JointSpec", "App"]


@dataclass(frozen=True)
class JointSpec:
    """One controlled joint, as the metrics see it (column names of :attr:`App.columns`)."""

    name: str
    node: int
    target_rad: float
    #: Time after which the reference is at rest; the residual-vibration window starts here (s).
    motion_end_s: float
    position_col: str
    reference_col: str
    demand_col: str
    command_col: str
    torque_limit_nm: float


class App(ABC):
    """A controller application: estimate -> plan -> law -> limit for one plant.

    Pure: no bus, no clock. The loop feeds it the decoded feedback of each tick and sends the
    torques it returns.
    """

    #: Drive nodes, in the order :meth:`tick` returns their torques.
    node_ids: tuple[int, ...]
    #: DBC role of the per-tick feedback frame of each node (``encoders``/``joint_position``).
    feedback_role: str
    #: Names of the values of :meth:`tick`'s log row.
    columns: tuple[str, ...]
    joints: tuple[JointSpec, ...]
    limiters: tuple[TorqueLimiter, ...]

    @abstractmethod
    def reset(self) -> None:
        """Back to the state before tick 0."""

    @abstractmethod
    def tick(self, k: int, t_s: float, feedback: dict[int, tuple]) -> tuple[list[float], tuple]:
        """Compute tick *k* at nominal time *t_s* from the decoded feedback per node.

        :returns: the limited torque per node (Nm, in :attr:`node_ids` order) and the log row.
        """

    def preflight(self) -> None:
        """Checks before the drives are enabled; raise :class:`~firmware_py.errors.StartupRefused`
        to refuse. Default: nothing to check."""
