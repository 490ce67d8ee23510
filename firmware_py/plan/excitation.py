"""The identification experiment's motor trajectory (``canrig identify``; law ``identify``).

A bounded excitation of the SEA link's vibration mode, tracked by the same RISE law, limiter,
supervisor and watchdogs as every run:

1. **approach**: the eq. 37 bang-bang move from the motor's start position to the operating point
   ``theta_op = q_d + G sin(q_d) / K`` (the task's target) in ``approach_s`` (slow, so it excites
   the link little);
2. **settle**: ``settle_s`` at rest;
3. **steps**: ``steps`` motor-position steps of ``step_rad``, alternately up to
   ``theta_op + step_rad`` and back to ``theta_op``, each a bang-bang move of ``step_time_s``
   (short against the link's period, so it excites the mode almost as an ideal step would),
   each followed by ``hold_s`` at rest, during which the link rings freely with the motor held.

A step is broadband: it needs no prior guess of the frequency, and its free ring is the motor-held
mode the planners have to cancel. Position, velocity and acceleration are exact (piecewise
polynomial). The bounds keep the excitation small and slow whatever is configured: at most
:data:`MAX_STEP_RAD`, at least :data:`MIN_STEP_TIME_S` per step (peak speed ``2 step / step_time``).
"""

from __future__ import annotations

from dataclasses import dataclass

from canrig.firmware_py.plan.trajectory import BangBangTrajectory
from canrig.runtime.configfile import require

__all__ = ["MAX_STEP_RAD", "MIN_STEP_TIME_S", "ExcitationParams", "ExcitationPlanner"]

#: Largest motor step (rad, 5.7 deg): the link stays near the operating point it is identified at.
MAX_STEP_RAD = 0.1
#: Shortest step move (s): the peak motor speed of a step is ``2 step_rad / step_time_s``.
MIN_STEP_TIME_S = 0.01


@dataclass(frozen=True)
class ExcitationParams:
    """Table ``[controller.excitation]``."""

    #: Duration of the move to the operating point (s).
    approach_s: float = 2.0
    #: Rest before the first step (s).
    settle_s: float = 0.5
    #: Motor-position step (rad); the link moves about K / (K + G cos q) of it.
    step_rad: float = 0.02
    #: Duration of each step move (s).
    step_time_s: float = 0.04
    #: Rest after each step, while the link rings (s).
    hold_s: float = 3.0
    #: Number of steps (up, back, up, ...).
    steps: int = 2

    def __post_init__(self) -> None:
        require(self.approach_s > 0, "approach_s", self.approach_s, "must be > 0")
        require(self.settle_s >= 0, "settle_s", self.settle_s, "must be >= 0")
        require(
            0 < abs(self.step_rad) <= MAX_STEP_RAD,
            "step_rad",
            self.step_rad,
            f"must be non-zero and at most {MAX_STEP_RAD} rad in magnitude (a bounded excitation)",
        )
        require(
            self.step_time_s >= MIN_STEP_TIME_S,
            "step_time_s",
            self.step_time_s,
            f"must be >= {MIN_STEP_TIME_S} s (peak motor speed 2 step_rad / step_time_s)",
        )
        require(self.hold_s > 0, "hold_s", self.hold_s, "must be > 0")
        require(self.steps >= 1, "steps", self.steps, "must be >= 1")

    @property
    def first_step_s(self) -> float:
        """When the first step starts (s)."""
        return self.approach_s + self.settle_s

    @property
    def motion_end_s(self) -> float:
        """When the last step move ends (s)."""
        return self.first_step_s + (self.steps - 1) * (self.step_time_s + self.hold_s) + self.step_time_s

    @property
    def duration_s(self) -> float:
        """Length of the whole experiment, the last hold included (s)."""
        return self.first_step_s + self.steps * (self.step_time_s + self.hold_s)

    @property
    def peak_speed_rad_s(self) -> float:
        """Peak motor speed of a step move (rad/s)."""
        return 2.0 * abs(self.step_rad) / self.step_time_s


class ExcitationPlanner:
    """``theta_d(t)``: approach, settle, then the steps, with exact derivatives.

    :param start: motor position at t = 0 (rad).
    :param operating_rad: theta_op, the motor position of the operating point (rad).
    :param params: the experiment.
    """

    def __init__(self, start: float, operating_rad: float, params: ExcitationParams) -> None:
        self.params = params
        self.operating_rad = operating_rad
        self._approach = BangBangTrajectory(start, operating_rad, params.approach_s / 2.0)
        self._steps: list[tuple[float, BangBangTrajectory]] = []
        level = operating_rad
        t = params.first_step_s
        for i in range(params.steps):
            target = operating_rad + params.step_rad if i % 2 == 0 else operating_rad
            self._steps.append((t, BangBangTrajectory(level, target, params.step_time_s / 2.0)))
            level = target
            t += params.step_time_s + params.hold_s
        #: Time after which the trajectory is at rest for good (s).
        self.end_s = params.motion_end_s

    def __call__(self, t: float) -> tuple[float, float, float]:
        """``(theta_d, theta_d', theta_d'')`` at time *t* (s)."""
        for t0, move in reversed(self._steps):
            if t >= t0:
                return move(t - t0)
        return self._approach(t)
