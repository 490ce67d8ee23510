"""Run metrics (SPEC section 5), computed from the controller's per-tick samples.

Per joint, with ``error = reference - position`` (the SEA's reference is the set point q_d):

- ``settling_time_s``: time of the last entry into ``|error| <= 0.5 deg`` after which the joint
  stays inside until the end (``null`` if it is outside at the end);
- ``overshoot_rad``: how far the position goes past the target in the direction of the motion
  (0 if never);
- ``residual_pp_rad``: peak-to-peak of the position from ``motion_end_s`` to the end;
- ``steady_state_error_rad``: mean error over the last 0.5 s (the whole run if shorter);
- ``peak_demand_nm`` / ``peak_torque_nm``: largest |torque| the law asked for / that was commanded;
  ``limit_hit``: the demand exceeded ``torque_limit_nm`` at least once;
- ``rms_error_rad``, ``rms_error_after_2s_rad``, ``max_error_after_2s_rad`` (``null`` if the run
  is not longer than 2 s);
- ``torque_bound_nm``: the a-priori bound the firmware checked before enabling (``null``: none).

A *tracking* joint (the arm's: its reference moves forever, ``JointSpec.motion_end_s is None``) has
no set point and never comes to rest, so ``target_rad``, ``motion_end_s`` and ``residual_pp_rad``
are ``null``; ``settling_time_s`` is the last entry of the tracking error into the 0.5 deg band
for good, and ``overshoot_rad`` is the largest error of the opposite sign to the initial error
(how far the joint went past the moving reference after catching up with it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["SETTLING_BAND_RAD", "joint_metrics"]

#: Settling band: 0.5 deg.
SETTLING_BAND_RAD = math.radians(0.5)


def _f(x: float | None) -> float | None:
    return None if x is None else float(x)


def joint_metrics(columns: Sequence[str], rows: Sequence[tuple], joint: Any) -> dict[str, Any]:
    """Metrics of one joint (a :class:`firmware_py.apps.JointSpec`) from the sample table."""
    out: dict[str, Any] = {
        "name": joint.name, "node": joint.node, "target_rad": joint.target_rad,
        "motion_end_s": joint.motion_end_s, "torque_limit_nm": joint.torque_limit_nm,
        "torque_bound_nm": getattr(joint, "torque_bound_nm", None),
    }
    if not rows:
        out.update({k: None for k in (
            "settling_time_s", "overshoot_rad", "residual_pp_rad", "steady_state_error_rad",
            "peak_demand_nm", "peak_torque_nm", "rms_error_rad", "rms_error_after_2s_rad",
            "max_error_after_2s_rad", "final_position_rad")})
        out["limit_hit"] = False
        return out
    data = np.asarray(rows, dtype=float)
    col = {c: i for i, c in enumerate(columns)}
    t = data[:, col["t_s"]]
    pos = data[:, col[joint.position_col]]
    ref = data[:, col[joint.reference_col]]
    demand = data[:, col[joint.demand_col]]
    cmd = data[:, col[joint.command_col]]
    err = ref - pos

    outside = np.abs(err) > SETTLING_BAND_RAD
    if outside[-1]:
        settling = None
    elif not outside.any():
        settling = float(t[0])
    else:
        settling = float(t[np.nonzero(outside)[0][-1] + 1])

    if joint.motion_end_s is None:  # tracking: measured against the moving reference
        direction = math.copysign(1.0, err[0]) if err[0] != 0.0 else 1.0
        overshoot = max(0.0, float(np.max(-direction * err)))
        residual = None
    else:
        direction = math.copysign(1.0, joint.target_rad - pos[0]) if joint.target_rad != pos[0] else 1.0
        overshoot = max(0.0, float(np.max(direction * (pos - joint.target_rad))))
        after_motion = t >= joint.motion_end_s
        residual = float(np.ptp(pos[after_motion])) if after_motion.any() else None
    tail = t >= t[-1] - 0.5 + 1e-12
    after2 = t >= 2.0
    out.update({
        "settling_time_s": settling,
        "overshoot_rad": overshoot,
        "residual_pp_rad": _f(residual),
        "steady_state_error_rad": float(np.mean(err[tail])),
        "peak_demand_nm": float(np.max(np.abs(demand))),
        "peak_torque_nm": float(np.max(np.abs(cmd))),
        "limit_hit": bool(np.any(np.abs(demand) > joint.torque_limit_nm)),
        "rms_error_rad": float(np.sqrt(np.mean(err ** 2))),
        "rms_error_after_2s_rad": float(np.sqrt(np.mean(err[after2] ** 2))) if after2.any() else None,
        "max_error_after_2s_rad": float(np.max(np.abs(err[after2]))) if after2.any() else None,
        "final_position_rad": float(pos[-1]),
    })
    return out
