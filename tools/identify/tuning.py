"""Planner settings for an identified mode, and the retuned configuration (``identified.toml``).

- **ZVDD** (``[controller.zvdd] omega_rad_s``): the identified natural frequency ``omega_n``. The
  undamped ZVDD cancels a mode at its design frequency with zero first and second derivatives of
  the residual there; for the link's damping (zeta 0.02-0.05) designing at ``omega_n`` or at the
  damped ``omega_d`` changes the residual ratio by less than 1e-6.
- **FIR-DF** (``[controller.fir] omega_c_rad_s``): if the configured filter already keeps the
  worst residual ratio ``|W(phi)|`` (eq. 14 of Yin et al. 2018) over ``omega_n (1 +/- margin)``
  within its stop band (:data:`STOP_BAND` = 5 %, the paper's criterion), it is kept as it is;
  otherwise the start of the stop band is moved to where that worst ratio is smallest.
  ``margin`` = 10 % by default (gravity alone moves the frequency by 2 % between q = 0 and the
  target, which the link crosses during the motion, and a margin keeps the design from relying on
  an exact cancellation). ``N``, ``Tp`` and ``omega_B`` stay as configured, so the shaped motion
  keeps its duration (``2 t1 + Tp``, 1.6 s with the paper's values) and the comparison after
  1.6 s stays fair.
  Scaling the whole filter with the frequency (``Tp`` and both edges) would keep the relative
  response but stretch the motion to 2.03 s at -30 %; keeping ``omega_C`` at 8.5 rad/s leaves
  ``|W|`` = 0.14 at 8.06 rad/s (-30 %), the optimum 0.05.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from canrig.firmware_py.plan.fir import FirParams, fir_coefficients
from canrig.firmware_py.plan.shaper import residual_ratio
from canrig.firmware_py.plan.zvdd import ZvddParams, zvdd_impulses
from canrig.runtime.configfile import to_table

__all__ = ["DEFAULT_MARGIN", "STOP_BAND", "Tuning", "fir_for", "retuned_doc", "tune"]

#: Relative band around the identified frequency the FIR-DF is designed for.
DEFAULT_MARGIN = 0.10
#: A worst residual ratio up to this is inside the FIR-DF's stop band: the filter is kept.
STOP_BAND = 0.05
#: The planner of the identification experiment: a configuration that plans it (the law
#: ``identify``, or any law with ``[run] planner = "excitation"``) is not a motion to retune, and
#: identified.toml runs paper A's ``rise-fir`` instead.
_EXPERIMENT = "excitation"


def _plans_the_experiment(run: dict[str, Any]) -> bool:
    from canrig.firmware_py.apps.sea import SeaApp
    from canrig.firmware_py.laws.registry import load_law
    from canrig.runtime.plugins import PluginError

    try:
        law_cls = load_law(str(run.get("law", SeaApp.default_law)))
    except PluginError:
        return False
    return SeaApp.planner_for(law_cls, run.get("planner") or None) == _EXPERIMENT and not run.get("reference")


@dataclass(frozen=True)
class Tuning:
    """The retuned planners and what they leave of an undamped mode at the identified frequency."""

    omega_rad_s: float
    margin: float
    fir: FirParams
    zvdd: ZvddParams
    #: The configured FIR-DF already had the mode in its stop band and was kept.
    fir_kept: bool
    #: Worst residual ratio over omega (1 +/- margin), before (as configured) and after retuning.
    fir_worst_before: float
    fir_worst_after: float
    zvdd_worst_before: float
    zvdd_worst_after: float

    def to_json(self) -> dict[str, Any]:
        return {
            "margin": self.margin,
            "fir": {
                "kept": self.fir_kept,
                "omega_b_rad_s": self.fir.omega_b_rad_s,
                "omega_c_rad_s": self.fir.omega_c_rad_s,
                "n": self.fir.n,
                "tp_s": self.fir.tp_s,
            },
            "zvdd": {"omega_rad_s": self.zvdd.omega_rad_s},
            "worst_residual_ratio": {
                "fir": {"configured": round(self.fir_worst_before, 5), "retuned": round(self.fir_worst_after, 5)},
                "zvdd": {"configured": round(self.zvdd_worst_before, 5), "retuned": round(self.zvdd_worst_after, 5)},
            },
        }


def _band(omega: float, margin: float) -> np.ndarray:
    return np.linspace(omega * (1.0 - margin), omega * (1.0 + margin), 41)


def _fir_worst(p: FirParams, omegas: np.ndarray) -> float:
    c = np.asarray(fir_coefficients(p))
    half = (c.size - 1) / 2.0
    phi = omegas[:, None] * p.spacing_s
    w = np.cos((np.arange(c.size)[None, :] - half) * phi) @ c
    return float(np.max(np.abs(w)))


def fir_for(omega: float, base: FirParams, margin: float = DEFAULT_MARGIN) -> FirParams:
    """*base* with ``omega_c_rad_s`` minimising the worst ``|W|`` over ``omega (1 +/- margin)``.

    The search runs over ``omega_B + 0.5`` to 95 % of ``pi / T`` (``T = Tp / N``) in 0.01 rad/s.
    """
    omegas = _band(omega, margin)
    top = 0.95 * math.pi / base.spacing_s
    grid = np.arange(base.omega_b_rad_s + 0.5, top, 0.01)
    best = min(grid, key=lambda wc: _fir_worst(dataclasses.replace(base, omega_c_rad_s=float(wc)), omegas))
    return dataclasses.replace(base, omega_c_rad_s=round(float(best), 2))


def tune(omega: float, fir: FirParams, zvdd: ZvddParams, margin: float = DEFAULT_MARGIN) -> Tuning:
    """Retune both planners for the identified natural frequency *omega* (rad/s)."""
    omegas = _band(omega, margin)
    kept = _fir_worst(fir, omegas) <= STOP_BAND
    new_fir = fir if kept else fir_for(omega, fir, margin)
    new_zvdd = ZvddParams(omega_rad_s=round(omega, 4))

    def zworst(p: ZvddParams) -> float:
        imp = zvdd_impulses(p)
        return max(residual_ratio(imp, float(w)) for w in omegas)

    return Tuning(
        omega_rad_s=omega,
        margin=margin,
        fir=new_fir,
        zvdd=new_zvdd,
        fir_kept=kept,
        fir_worst_before=_fir_worst(fir, omegas),
        fir_worst_after=_fir_worst(new_fir, omegas),
        zvdd_worst_before=zworst(zvdd),
        zvdd_worst_after=zworst(new_zvdd),
    )


def retuned_doc(doc: dict[str, Any], tuning: Tuning) -> dict[str, Any]:
    """The configuration document *doc* (a resolved ``config.toml``) with both planners retuned.

    ``[controller.fir]`` and ``[controller.zvdd]`` are both written, whatever the law, so
    ``canrig run --config identified.toml --law rise-zvdd`` uses the retuned ZVDD too. A
    configuration of the identification experiment itself becomes a ``rise-fir`` run of the
    default length.
    """
    out = copy.deepcopy(doc)
    run = out.setdefault("run", {})
    if _plans_the_experiment(run):
        run["law"] = "rise-fir"
        run.pop("planner", None)
        run.pop("duration_s", None)
    ctrl = out.setdefault("controller", {})
    ctrl.pop("excitation", None)
    ctrl["fir"] = to_table(tuning.fir)
    ctrl["zvdd"] = to_table(tuning.zvdd)
    return out
