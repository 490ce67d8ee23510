"""Run metrics (:ref:`metrics-definitions`), computed from the controller's per-tick samples.

Per joint, with ``error = reference - position`` (the SEA's reference is the set point q_d):

- ``settling_time_s``: time of the last entry into ``|error| <= 0.5 deg`` after which the joint
  stays inside until the end (``null`` if it is outside at the end);
- ``overshoot_rad``: how far the position goes past the target in the direction of the motion
  (0 if never);
- ``residual_pp_rad``: peak-to-peak of the position from ``motion_end_s`` to the end;
- ``steady_state_error_rad``: mean error over the last 0.5 s (the whole run if shorter);
- ``peak_demand_nm`` / ``peak_torque_nm``: largest ``|torque|`` the law asked for / that was commanded;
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
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

__all__ = ["CHUNK_ROWS", "SETTLING_BAND_RAD", "joint_metrics", "joint_metrics_chunked"]

#: Settling band: 0.5 deg.
SETTLING_BAND_RAD = math.radians(0.5)


_KEYS = (
    "settling_time_s",
    "overshoot_rad",
    "residual_pp_rad",
    "steady_state_error_rad",
    "peak_demand_nm",
    "peak_torque_nm",
    "rms_error_rad",
    "rms_error_after_2s_rad",
    "max_error_after_2s_rad",
    "final_position_rad",
)

#: Rows per chunk when the samples are read back from disk: runs up to this many ticks get
#: exactly the numbers of one pass over the whole table; longer runs differ only in the rounding
#: of the sums behind the RMS errors (chunk sums added up).
CHUNK_ROWS = 65536


def joint_metrics(columns: Sequence[str], rows: Sequence[tuple] | Any, joint: Any) -> dict[str, Any]:
    """Metrics of one joint (a :class:`canrig.firmware_py.apps.JointSpec`) from the sample table.

    :param rows: a sequence of rows, or a :class:`canrig.tools.run.samples.SampleStream` (read back
        in chunks of :data:`CHUNK_ROWS`: memory does not grow with the run).
    """
    if hasattr(rows, "chunks"):
        chunks: Iterable[np.ndarray] = rows.chunks(CHUNK_ROWS)
    else:
        chunks = [np.asarray(rows, dtype=float)] if len(rows) else []
    return joint_metrics_chunked(columns, chunks, joint)


def joint_metrics_chunked(columns: Sequence[str], chunks: Iterable[np.ndarray], joint: Any) -> dict[str, Any]:
    """:func:`joint_metrics` over the sample table given as consecutive row blocks (2-D arrays)."""
    out: dict[str, Any] = {
        "name": joint.name,
        "node": joint.node,
        "target_rad": joint.target_rad,
        "motion_end_s": joint.motion_end_s,
        "torque_limit_nm": joint.torque_limit_nm,
        "torque_bound_nm": getattr(joint, "torque_bound_nm", None),
    }
    col = {c: i for i, c in enumerate(columns)}
    it, ip, ir, idm, ic = (
        col["t_s"],
        col[joint.position_col],
        col[joint.reference_col],
        col[joint.demand_col],
        col[joint.command_col],
    )
    tracking = joint.motion_end_s is None
    n = n2 = 0
    direction = 0.0
    settle: float | None = None
    settle_next = False  # the last outside sample ended a chunk: the next chunk's first t settles
    any_outside = last_outside = False
    overshoot = -math.inf
    res_lo, res_hi = math.inf, -math.inf
    peak_demand = peak_cmd = max2 = -math.inf
    limit_hit = False
    sq = sq2 = 0.0
    t_first = final_pos = 0.0
    tail: list[tuple[np.ndarray, np.ndarray]] = []  # (t, err) blocks covering the last 0.5 s
    for data in chunks:
        if not len(data):
            continue
        t, pos, ref, demand, cmd = data[:, it], data[:, ip], data[:, ir], data[:, idm], data[:, ic]
        err = ref - pos
        if n == 0:
            t_first = float(t[0])
            if tracking:
                direction = math.copysign(1.0, err[0]) if err[0] != 0.0 else 1.0
            else:
                direction = math.copysign(1.0, joint.target_rad - pos[0]) if joint.target_rad != pos[0] else 1.0
        if settle_next:
            settle, settle_next = float(t[0]), False
        outside = np.abs(err) > SETTLING_BAND_RAD
        where = np.nonzero(outside)[0]
        if len(where):
            any_outside = True
            j = where[-1] + 1
            if j < len(t):
                settle = float(t[j])
            else:
                settle, settle_next = None, True
        last_outside = bool(outside[-1])
        if tracking:
            overshoot = max(overshoot, float(np.max(-direction * err)))
        else:
            overshoot = max(overshoot, float(np.max(direction * (pos - joint.target_rad))))
            after_motion = t >= joint.motion_end_s
            if after_motion.any():
                p = pos[after_motion]
                res_lo, res_hi = min(res_lo, float(np.min(p))), max(res_hi, float(np.max(p)))
        peak_demand = max(peak_demand, float(np.max(np.abs(demand))))
        peak_cmd = max(peak_cmd, float(np.max(np.abs(cmd))))
        limit_hit = limit_hit or bool(np.any(np.abs(demand) > joint.torque_limit_nm))
        sq += float(np.sum(err**2))
        n += len(t)
        after2 = t >= 2.0
        if after2.any():
            e2 = err[after2]
            sq2 += float(np.sum(e2**2))
            n2 += len(e2)
            max2 = max(max2, float(np.max(np.abs(e2))))
        final_pos = float(pos[-1])
        tail.append((t, err))
        while len(tail) > 1 and tail[1][0][0] <= t[-1] - 0.5:
            tail.pop(0)
    if n == 0:
        out.update(dict.fromkeys(_KEYS))
        out["limit_hit"] = False
        return out
    tt = np.concatenate([b[0] for b in tail]) if len(tail) > 1 else tail[0][0]
    te = np.concatenate([b[1] for b in tail]) if len(tail) > 1 else tail[0][1]
    if last_outside:
        settle = None
    elif not any_outside:
        settle = t_first
    out.update(
        {
            "settling_time_s": settle,
            "overshoot_rad": max(0.0, overshoot),
            "residual_pp_rad": None if tracking or res_hi < res_lo else res_hi - res_lo,
            "steady_state_error_rad": float(np.mean(te[tt >= tt[-1] - 0.5 + 1e-12])),
            "peak_demand_nm": peak_demand,
            "peak_torque_nm": peak_cmd,
            "limit_hit": limit_hit,
            "rms_error_rad": math.sqrt(sq / n),
            "rms_error_after_2s_rad": math.sqrt(sq2 / n2) if n2 else None,
            "max_error_after_2s_rad": max2 if n2 else None,
            "final_position_rad": final_pos,
        }
    )
    return out
