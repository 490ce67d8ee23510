"""The closed-loop check of ``canrig identify`` in ``canrig report``.

For every rig of the robustness sweep (link inertia scaled so the link frequency moves -30 % ...
+50 %; the controller not told): run the identification experiment (law ``identify``), identify the
mode from its trace exactly as ``canrig identify TRACE`` does, retune both planners
(:func:`canrig.tools.identify.tuning.tune`), and run ``rise-zvdd`` and ``rise-fir`` again on the same
rig with the retuned tables. The nominal-tuning residuals are the sweep's own runs.

The rig's **true** link frequency, against which the identification is judged, is the motor-held
natural frequency ``sqrt((K + G cos q0) / M)`` of the rig's parameters at the operating point
``q0`` of the identification window (the mean measured link position there), and the true damping
ratio ``C / (2 M omega)``: the mode the planners must cancel, with the motor held by its position
loop, as it is during the ring.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from canrig.firmware_py.plan.excitation import ExcitationParams
from canrig.rig_sim.plants.sea import SeaParams
from canrig.runtime.configfile import to_table
from canrig.tools.report.plan import RunSpec, inertia_for_shift

__all__ = [
    "IDENTIFY_LAWS",
    "CheckRow",
    "Identified",
    "TunedRunSpec",
    "check_rows",
    "identify_run_name",
    "identify_runs",
    "identify_specs",
    "true_mode",
    "tuned_run_name",
    "tuned_specs",
]

#: The planners rerun with the identified tuning.
IDENTIFY_LAWS = ("rise-zvdd", "rise-fir")


def _pct(shift: float) -> str:
    return f"{round(shift * 100):+d}pct"


def identify_run_name(shift: float) -> str:
    return f"identify-{_pct(shift)}"


def tuned_run_name(law: str, shift: float) -> str:
    return f"retuned-{law}-{_pct(shift)}"


@dataclass(frozen=True)
class TunedRunSpec(RunSpec):
    """A report run with controller tables of its own (the retuned planners)."""

    controller: dict[str, Any] = field(default_factory=dict)

    def doc(self) -> dict[str, Any]:
        out = super().doc()
        if self.controller:
            out["controller"] = {k: dict(v) for k, v in self.controller.items()}
        return out


def _rig(shift: float) -> dict[str, Any]:
    return {"link_inertia_kg_m2": inertia_for_shift(shift)} if shift else {}


def identify_specs(shifts: Sequence[float]) -> list[RunSpec]:
    """One identification experiment per shifted rig (its full length)."""
    duration = ExcitationParams().duration_s
    return [RunSpec(identify_run_name(s), "sea", "identify", duration, rig=_rig(s), shift=s) for s in shifts]


def true_mode(p: SeaParams, q0_rad: float) -> tuple[float, float]:
    """``(omega, zeta)`` of the rig's link with the motor held, linearised at *q0_rad*."""
    w = math.sqrt((p.stiffness_nm_per_rad + p.gravity_nm * math.cos(q0_rad)) / p.link_inertia_kg_m2)
    return w, p.link_damping_nm_s_per_rad / (2.0 * p.link_inertia_kg_m2 * w)


@dataclass(frozen=True)
class Identified:
    """One shifted rig's identification."""

    shift: float
    true_rad_s: float
    true_zeta: float
    omega: Any  # canrig.tools.identify.fit.Estimate
    zeta: Any
    operating_point_rad: float
    fir: Any  # FirParams, retuned
    zvdd: Any  # ZvddParams, retuned
    json: dict[str, Any]


def identify_runs(run_dirs: Mapping[float, Path]) -> dict[float, Identified]:
    """Identify each experiment's trace (window from the end of the approach, as ``canrig identify``)."""
    from canrig.tools.identify.analyse import Settings, identify_trace
    from canrig.tools.identify.output import to_json
    from canrig.tools.run.config import resolve

    exc = ExcitationParams()
    fir = resolve(None, {"plant": "sea", "law": "rise-fir"}).controller.tables["fir"]
    zvdd = resolve(None, {"plant": "sea", "law": "rise-zvdd"}).controller.tables["zvdd"]
    out = {}
    for shift, run_dir in run_dirs.items():
        resolved = resolve(run_dir / "config.toml")
        settings = Settings(rate_hz=resolved.run.rate_hz, window=(exc.approach_s, None), fir=fir, zvdd=zvdd)
        ident = identify_trace(run_dir / "trace.log", settings)
        w, z = true_mode(resolved.rig.plant_params, ident.fit.operating_point_rad)
        out[shift] = Identified(
            shift=shift,
            true_rad_s=w,
            true_zeta=z,
            omega=ident.fit.omega_n,
            zeta=ident.fit.zeta,
            operating_point_rad=ident.fit.operating_point_rad,
            fir=ident.tuning.fir,
            zvdd=ident.tuning.zvdd,
            json=to_json(ident),
        )
    return out


def tuned_specs(identified: Mapping[float, Identified], duration_s: float) -> list[TunedRunSpec]:
    """``rise-zvdd`` and ``rise-fir`` on each shifted rig with the identified tuning."""
    specs = []
    for shift, ident in identified.items():
        tables = {"fir": to_table(ident.fir), "zvdd": to_table(ident.zvdd)}
        for law in IDENTIFY_LAWS:
            specs.append(
                TunedRunSpec(
                    tuned_run_name(law, shift), "sea", law, duration_s, rig=_rig(shift), shift=shift, controller=tables
                )
            )
    return specs


@dataclass(frozen=True)
class CheckRow:
    """One shift of the closed-loop check (angles in degrees)."""

    shift: float
    true_rad_s: float
    identified_rad_s: float
    ci95: tuple[float, float]
    freq_error_pct: float
    true_zeta: float
    identified_zeta: float
    zeta_error_pct: float
    #: law -> residual after 1.6 s, nominal tuning / identified tuning (deg pp).
    nominal_deg: dict[str, float]
    retuned_deg: dict[str, float]
    #: law -> residual after the retuned motion's own end (deg pp) and that end (s).
    retuned_own_deg: dict[str, float]
    retuned_end_s: dict[str, float]


def check_rows(
    identified: Mapping[float, Identified],
    nominal_deg: Mapping[str, Mapping[float, float]],
    retuned_deg: Mapping[str, Mapping[float, float]],
    retuned_metrics: Mapping[str, Mapping[float, Mapping[str, Any]]],
) -> list[CheckRow]:
    """The table's rows, in shift order."""
    rows = []
    for shift in sorted(identified):
        ident = identified[shift]
        own = {law: retuned_metrics[law][shift]["joints"][0] for law in IDENTIFY_LAWS}
        rows.append(
            CheckRow(
                shift=shift,
                true_rad_s=ident.true_rad_s,
                identified_rad_s=ident.omega.value,
                ci95=ident.omega.ci95,
                freq_error_pct=100.0 * (ident.omega.value / ident.true_rad_s - 1.0),
                true_zeta=ident.true_zeta,
                identified_zeta=ident.zeta.value,
                zeta_error_pct=100.0 * (ident.zeta.value / ident.true_zeta - 1.0),
                nominal_deg={law: nominal_deg[law][shift] for law in IDENTIFY_LAWS},
                retuned_deg={law: retuned_deg[law][shift] for law in IDENTIFY_LAWS},
                retuned_own_deg={law: math.degrees(own[law]["residual_pp_rad"]) for law in IDENTIFY_LAWS},
                retuned_end_s={law: own[law]["motion_end_s"] for law in IDENTIFY_LAWS},
            )
        )
    return rows
