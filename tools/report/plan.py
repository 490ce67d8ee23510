"""What ``canrig report`` runs: every law on its plant, plus paper A's robustness sweep.

Every run is a normal lockstep run through :func:`canrig.tools.run.session.run` (real frames over a fresh
virtual bus), with its own run folder under ``DIR/runs/<name>/``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from canrig.rig_sim.plants.sea import SeaParams

__all__ = [
    "ARM_ORDER",
    "SEA_ORDER",
    "SWEEP_LAWS",
    "SWEEP_SHIFTS",
    "RunSpec",
    "build_plan",
    "inertia_for_shift",
    "nominal_link_frequency",
    "sweep_run_name",
]

#: Paper A's controllers (Fig. 8) in the order the figures list them, plus our unshaped `rise`.
SEA_ORDER = ("sgc", "ogc", "esc", "rise-zvdd", "rise-fir", "rise")
#: Paper B's three laws.
ARM_ORDER = ("linear", "tanh", "atan")
#: The robustness sweep: the planners compared, and the shifts of the link frequency.
SWEEP_LAWS = ("rise-fir", "rise-zvdd", "rise")
SWEEP_SHIFTS = (-0.30, -0.20, -0.10, 0.0, 0.10, 0.20, 0.30, 0.40, 0.50)

SEA_DURATION_S = 5.0
ARM_DURATION_S = 10.0


@dataclass(frozen=True)
class RunSpec:
    """One run of the report."""

    name: str
    plant: str
    law: str
    duration_s: float
    #: Overrides of the plant's ``[rig.<plant>]`` table.
    rig: dict[str, Any] = field(default_factory=dict)
    #: Relative shift of the link frequency (sweep runs; 0 for the nominal plant).
    shift: float = 0.0
    #: Overrides of the drives' power stages, table ``[rig.power]`` (empty: the stock drives).
    power: dict[str, Any] = field(default_factory=dict)

    def doc(self) -> dict[str, Any]:
        """The configuration document of the run (defaults fill the rest)."""
        out: dict[str, Any] = {"run": {"plant": self.plant, "law": self.law, "duration_s": self.duration_s}}
        if self.rig:
            out["rig"] = {self.plant: dict(self.rig)}
        if self.power:
            out.setdefault("rig", {})["power"] = dict(self.power)
        return out


def nominal_link_frequency(p: SeaParams | None = None, q_rad: float = 0.6) -> float:
    """``sqrt((K + G cos q) / M)`` of the rig's SEA with the motor held, at the target (rad/s)."""
    p = p or SeaParams()
    return math.sqrt((p.stiffness_nm_per_rad + p.gravity_nm * math.cos(q_rad)) / p.link_inertia_kg_m2)


def inertia_for_shift(shift: float, p: SeaParams | None = None) -> float:
    """Link inertia that moves the link frequency by *shift* (relative): ``M / (1 + shift)^2``."""
    p = p or SeaParams()
    return p.link_inertia_kg_m2 / (1.0 + shift) ** 2


def build_plan(sweep: bool = True) -> list[RunSpec]:
    """Every run of the report: SEA laws, arm laws, then the sweep (the nominal point is shared)."""
    runs = [RunSpec(f"sea-{law}", "sea", law, SEA_DURATION_S) for law in SEA_ORDER]
    runs += [RunSpec(f"arm2-{law}", "arm2", law, ARM_DURATION_S) for law in ARM_ORDER]
    if sweep:
        for shift in SWEEP_SHIFTS:
            if shift == 0.0:
                continue
            m = inertia_for_shift(shift)
            for law in SWEEP_LAWS:
                runs.append(
                    RunSpec(
                        f"sweep-{law}-{round(shift * 100):+d}pct",
                        "sea",
                        law,
                        SEA_DURATION_S,
                        rig={"link_inertia_kg_m2": m},
                        shift=shift,
                    )
                )
    return runs


def sweep_run_name(law: str, shift: float) -> str:
    """Name of the sweep run of *law* at *shift* (the nominal point is the paper A run)."""
    return f"sea-{law}" if shift == 0.0 else f"sweep-{law}-{round(shift * 100):+d}pct"
