"""Paper A's laws (Yin et al. 2018) as registered laws of the SEA: ``rise-fir``, ``rise-zvdd``,
``rise``, ``identify`` (RISE, eqs. 19-20, each with its planner) and ``sgc``, ``ogc``, ``esc`` (the
PD-type set-point regulators of eqs. 38-40).

Each is a thin adapter from the law protocol's ``update(x)`` (:class:`~canrig.firmware_py.laws.protocol.SeaInput`)
to the law's own interface (:mod:`~canrig.firmware_py.laws.rise`, :mod:`~canrig.firmware_py.laws.regulators`),
registered in ``canrig.laws`` by canrig's ``pyproject.toml``. They keep the papers' table names
(``[controller.rise]``, ``[controller.sgc]``, ...) and read the controller's model of the SEA
(``[controller.sea]``: K, G, q_d); ``planner`` names the reference each one tracks
(:data:`canrig.firmware_py.apps.sea.PLANNERS`): the FIR-DF-shaped, ZVDD-shaped or bare base
trajectory, the identification experiment's excitation, or (the regulators) the set point
theta_p = q_d + G sin(q_d) / K, which they regulate to whatever the reference says.
"""

from __future__ import annotations

from typing import Any, ClassVar

from canrig.firmware_py.laws.protocol import SeaInput
from canrig.firmware_py.laws.regulators import EscGains, EscLaw, OgcGains, OgcLaw, SgcGains, SgcLaw
from canrig.firmware_py.laws.rise import RiseGains, RiseLaw

__all__ = ["Esc", "Identify", "Ogc", "Rise", "RiseFir", "RiseZvdd", "Sgc"]


class _PaperA:
    """Shared adapter: the wrapped law's ``update(theta_d, theta_d', theta, theta', q)``."""

    plants: ClassVar[tuple[str, ...]] = ("sea",)
    tables: ClassVar[dict[str, type]]
    #: The planner the law tracks (a key of canrig.firmware_py.apps.sea.PLANNERS).
    planner: ClassVar[str]
    law: Any

    def __init__(self, tables: dict[str, Any], period_s: float, model: Any) -> None:
        self.period_s = period_s
        self.law = self._make(tables, period_s, model)
        self.log_columns: tuple[str, ...] = tuple(self.law.log_columns)

    def _make(self, tables: dict[str, Any], period_s: float, model: Any) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError

    def reset(self) -> None:
        self.law.reset()

    def log_row(self) -> tuple[float, ...]:
        return tuple(self.law.log_row())

    def update(self, x: SeaInput) -> float:
        return float(self.law.update(x.theta_d_rad, x.theta_d_dot_rad_s, x.theta_rad, x.theta_dot_rad_s, x.q_rad))


class _Rise(_PaperA):
    tables: ClassVar[dict[str, type]] = {"rise": RiseGains}

    def _make(self, tables: dict[str, Any], period_s: float, model: Any) -> Any:
        return RiseLaw(tables["rise"], model.stiffness_nm_per_rad, period_s)


class RiseFir(_Rise):
    """``rise-fir``: the eq. 37 base trajectory through the FIR-DF (eqs. 6-18), tracked by RISE
    (eqs. 19-20): the paper's proposed "plan + control"."""

    planner = "fir"


class RiseZvdd(_Rise):
    """``rise-zvdd``: the base trajectory through the undamped ZVDD shaper (paper's "IS"), tracked by RISE."""

    planner = "zvdd"


class Rise(_Rise):
    """``rise``: the bare base trajectory, no shaping, tracked by RISE (ours: the unshaped reference
    point of the robustness sweep)."""

    planner = "step"


class Identify(_Rise):
    """``identify``: the identification experiment of ``canrig identify`` (ours): a slow approach to
    the operating point, then bounded motor-position steps with holds, tracked by RISE."""

    planner = "excitation"


class _Regulator(_PaperA):
    planner = "none"
    _law: ClassVar[type]
    _table: ClassVar[str]

    def _make(self, tables: dict[str, Any], period_s: float, model: Any) -> Any:
        return self._law(tables[self._table], model.stiffness_nm_per_rad, model.gravity_nm, model.target_rad)


class Sgc(_Regulator):
    """``sgc``: PD + static gravity compensation (eq. 38)."""

    tables: ClassVar[dict[str, type]] = {"sgc": SgcGains}
    _law, _table = SgcLaw, "sgc"


class Ogc(_Regulator):
    """``ogc``: PD + online gravity compensation (eq. 39)."""

    tables: ClassVar[dict[str, type]] = {"ogc": OgcGains}
    _law, _table = OgcLaw, "ogc"


class Esc(_Regulator):
    """``esc``: energy shaping (eq. 40), with its Newton-Raphson counters in ``metrics.json``."""

    tables: ClassVar[dict[str, type]] = {"esc": EscGains}
    _law, _table = EscLaw, "esc"

    def __init__(self, tables: dict[str, Any], period_s: float, model: Any) -> None:
        super().__init__(tables, period_s, model)
        self.ticks = 0

    def update(self, x: SeaInput) -> float:
        self.ticks = round(x.t_s / self.period_s) + 1
        return super().update(x)

    def reset(self) -> None:
        super().reset()
        self.ticks = 0

    def diagnostics(self) -> dict[str, object]:
        """The Newton-Raphson counters (``controller.esc_newton`` of ``metrics.json``)."""
        law = self.law
        return {
            "esc_newton": {
                "ticks": self.ticks,
                "total_iterations": law.total_iterations,
                "max_iterations": law.max_iterations_seen,
                "non_converged": law.non_converged,
                "tolerance_rad": law.gains.tolerance_rad,
                "cap": law.gains.max_iterations,
            }
        }
