"""What the loop needs from a controller application (one per plant family)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

from canrig.dbc import message
from canrig.dbc.errors import ContractError, FrameError
from canrig.dbc.message_codec import Value
from canrig.firmware_py.limit import TorqueLimiter

__all__ = ["App", "JointSpec", "Plausibility", "dbc_torque_max_nm"]


def dbc_torque_max_nm() -> float:
    """The largest torque a TORQUE_COMMAND frame can carry (Nm), from the DBC (read when asked).

    :raises ContractError: if the DBC cannot be loaded or lacks the signal.
    """
    maximum = message("TORQUE_COMMAND_1").get_signal_by_name("target_torque").maximum
    if maximum is None:
        raise ContractError("TORQUE_COMMAND_1.target_torque has no maximum in the DBC")
    return float(maximum)


class Plausibility:
    """Rejects a sample no physical motion explains: a position that moved faster than
    *max_speed_rad_s* since the last accepted sample.

    :param max_speed_rad_s: fastest credible motion of any measured axis (rad/s).
    :param period_s: control period (s).
    """

    def __init__(self, max_speed_rad_s: float, period_s: float) -> None:
        self.max_speed_rad_s = max_speed_rad_s
        self.period_s = period_s
        self.reset()

    def reset(self) -> None:
        """Forget the last accepted sample."""
        self._last_k: int | None = None
        self._last: tuple[float, ...] = ()

    def check(self, k: int, positions: tuple[float, ...], names: tuple[str, ...]) -> int:
        """Periods since the last accepted sample (1 for the first one).

        :raises FrameError: ``implausible``, naming the axis, its motion and the limit.
        """
        if self._last_k is None:
            return 1
        elapsed = k - self._last_k
        step = self.max_speed_rad_s * elapsed * self.period_s
        for name, p, q in zip(names, positions, self._last):
            if abs(p - q) > step:
                raise FrameError(
                    "implausible",
                    f"tick {k}: {name} moved {p - q:+.4f} rad in {elapsed} period(s) "
                    f"(limit {self.max_speed_rad_s:g} rad/s)",
                )
        return elapsed

    def accept(self, k: int, positions: tuple[float, ...]) -> None:
        """Remember the sample of tick *k* as the last accepted one."""
        self._last_k, self._last = k, positions


@dataclass(frozen=True)
class JointSpec:
    """One controlled joint, as the metrics see it (column names of :attr:`App.columns`).

    A *set-point* joint (the SEA link) has a ``target_rad`` and a ``motion_end_s`` after which
    its reference is at rest. A *tracking* joint (the arm's, whose reference moves forever) has
    both ``None``: there is no target to overshoot and no rest to vibrate about, so the metrics
    measure it against the moving reference (see :mod:`canrig.tools.run.metrics`).
    """

    name: str
    node: int
    #: Set point (rad); ``None`` for a tracking joint.
    target_rad: float | None
    #: Time after which the reference is at rest; the residual-vibration window starts here (s).
    #: ``None``: the reference never comes to rest.
    motion_end_s: float | None
    position_col: str
    reference_col: str
    demand_col: str
    command_col: str
    torque_limit_nm: float
    #: A-priori bound on ``|demand|`` the firmware checked before enabling (Nm); ``None``: no bound.
    torque_bound_nm: float | None = None

    @property
    def tracking(self) -> bool:
        """The reference moves forever (no set point, no motion end)."""
        return self.motion_end_s is None


class App(ABC):
    """A controller application: estimate -> plan -> law -> limit for one plant.

    Pure: no bus, no clock. The loop feeds it the decoded feedback of each tick and sends the
    torques it returns.
    """

    #: The plant this application controls (``sea``, ``arm2``): the bring-up's PDO mapping.
    plant: str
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
    def tick(self, k: int, t_s: float, feedback: dict[int, tuple[Value, ...]]) -> tuple[list[float], tuple[float, ...]]:
        """Compute tick *k* at nominal time *t_s* from the decoded feedback per node.

        :returns: the limited torque per node (Nm, in :attr:`node_ids` order) and the log row.
        """

    #: Start even if :meth:`preflight` finds a reason to refuse (``run.force``); the finding is
    #: still reported in :meth:`diagnostics`.
    forced: bool = False

    def preflight(self) -> None:  # noqa: B027 - optional hook: most apps have nothing to check
        """Checks before the drives are enabled; raise :class:`~canrig.firmware_py.errors.StartupRefused`
        to refuse (unless :attr:`forced`). Default: nothing to check."""

    def diagnostics(self) -> dict[str, object]:
        """Counters and findings of the application for ``metrics.json`` (``controller``)."""
        return {}
