"""The numbers of the report, computed from the runs' samples and metrics (no judgement here)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["ArmRow", "SeaRow", "arm_row", "residual_after", "rise_time", "sea_row"]

#: Residual windows start here for every SEA run (the end of paper A's shaped motion).
COMPARE_FROM_S = 1.6


def residual_after(s: Mapping[str, np.ndarray], t0: float = COMPARE_FROM_S) -> float:
    """Peak-to-peak of q from *t0* to the end (rad)."""
    return float(np.ptp(s["q_rad"][s["t_s"] >= t0]))


def rise_time(s: Mapping[str, np.ndarray], target: float, fraction: float = 0.9) -> float | None:
    """First time q reaches *fraction* of *target* (s); ``None`` if never."""
    hit = np.nonzero(s["q_rad"] >= fraction * target)[0]
    return float(s["t_s"][hit[0]]) if hit.size else None


@dataclass(frozen=True)
class SeaRow:
    """One SEA controller's numbers."""

    law: str
    rise_time_s: float | None
    settling_time_s: float | None
    overshoot_deg: float
    motion_end_s: float
    residual_own_deg: float | None
    residual_1p6_deg: float
    final_twist_deg: float
    steady_state_error_deg: float
    peak_torque_nm: float
    limit_hit: bool


def sea_row(law: str, s: Mapping[str, np.ndarray], metrics: Mapping[str, Any]) -> SeaRow:
    """Numbers of one SEA run."""
    j = metrics["joints"][0]
    tail = s["t_s"] >= s["t_s"][-1] - 0.5 + 1e-12
    res_own = j["residual_pp_rad"]
    return SeaRow(
        law=law,
        rise_time_s=rise_time(s, j["target_rad"]),
        settling_time_s=j["settling_time_s"],
        overshoot_deg=math.degrees(j["overshoot_rad"]),
        motion_end_s=j["motion_end_s"],
        residual_own_deg=None if res_own is None else math.degrees(res_own),
        residual_1p6_deg=math.degrees(residual_after(s)),
        final_twist_deg=math.degrees(float(np.mean((s["theta_rad"] - s["q_rad"])[tail]))),
        steady_state_error_deg=math.degrees(j["steady_state_error_rad"]),
        peak_torque_nm=j["peak_torque_nm"],
        limit_hit=j["limit_hit"],
    )


@dataclass(frozen=True)
class ArmRow:
    """One arm law's numbers for one joint."""

    law: str
    joint: int
    settling_time_s: float | None
    overshoot_deg: float
    rms_error_after_2s_deg: float | None
    max_error_after_2s_deg: float | None
    start_demand_nm: float
    peak_demand_nm: float
    peak_torque_nm: float
    limit_nm: float
    bound_nm: float | None
    printed_bound_nm: float | None
    limit_hit: bool


def arm_row(
    law: str, joint: int, s: Mapping[str, np.ndarray], metrics: Mapping[str, Any], printed_bound_nm: float | None
) -> ArmRow:
    """Numbers of one joint of one arm run; *start_demand_nm* is the largest ``|demand|`` in 0.1 s."""
    j = metrics["joints"][joint - 1]
    first = s["t_s"] < 0.1

    def deg(x: float | None) -> float | None:
        return None if x is None else math.degrees(x)

    return ArmRow(
        law=law,
        joint=joint,
        settling_time_s=j["settling_time_s"],
        overshoot_deg=math.degrees(j["overshoot_rad"]),
        rms_error_after_2s_deg=deg(j["rms_error_after_2s_rad"]),
        max_error_after_2s_deg=deg(j["max_error_after_2s_rad"]),
        start_demand_nm=float(np.max(np.abs(s[f"tau{joint}_demand_nm"][first]))),
        peak_demand_nm=j["peak_demand_nm"],
        peak_torque_nm=j["peak_torque_nm"],
        limit_nm=j["torque_limit_nm"],
        bound_nm=j["torque_bound_nm"],
        printed_bound_nm=printed_bound_nm,
        limit_hit=j["limit_hit"],
    )
