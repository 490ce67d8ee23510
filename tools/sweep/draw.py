"""The plant's uncertainty: the distributions a Monte Carlo sweep draws each run's rig from.

Every run ``i`` of a sweep with seed ``S`` draws from its own generator,
``numpy.random.default_rng(SeedSequence(S, spawn_key=(i,)))``: the same (S, i) gives the same
plant on any machine and any worker, whatever ran before it. The rig's own seed (its encoder
noise) comes from the same sequence. Only the rig is drawn; the controller keeps its nominal
model (``[controller...]``): the sweep asks how a controller tuned for the nominal plant copes
with the plant it actually gets.

Nominal values are the ``[rig.sea]`` / ``[rig.arm2]`` tables of ``--config`` (the defaults without).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["DISTRIBUTIONS", "Distribution", "draw", "link_frequency_rad_s", "run_seed"]


@dataclass(frozen=True)
class Distribution:
    """How one parameter is drawn.

    :ivar key: the rig configuration key (``rig.<plant>.<key>``, or ``rig.<key>`` when *table* is
        ``rig``).
    :ivar kind: ``lognormal`` (nominal x exp(N(0, sigma))), ``normal`` (nominal x (1 + N(0, sigma)),
        clipped to [1 - clip, 1 + clip]), ``uniform`` (nominal x U(lo, hi)), ``uniform_abs`` (U(lo, hi)),
        ``factor`` (nominal x the shared factor *group*, drawn once per run as U(lo, hi)).
    """

    key: str
    kind: str
    table: str = "plant"
    sigma: float = 0.0
    clip: float = 1.0
    lo: float = 0.0
    hi: float = 0.0
    group: str = ""

    def describe(self) -> str:
        if self.kind == "lognormal":
            return f"nominal x exp(N(0, {self.sigma:g}))"
        if self.kind == "normal":
            return f"nominal x (1 + N(0, {self.sigma:g})), clipped to +-{self.clip:g}"
        if self.kind == "uniform":
            return f"nominal x U({self.lo:g}, {self.hi:g})"
        if self.kind == "uniform_abs":
            return f"U({self.lo:g}, {self.hi:g})"
        return f"nominal x {self.group} ~ U({self.lo:g}, {self.hi:g}), shared"


#: Per plant, in the order they are drawn (changing the order changes every draw).
DISTRIBUTIONS: dict[str, tuple[Distribution, ...]] = {
    "sea": (
        # link inertia M: sigma 0.2 in log -> the link frequency sqrt((K + G cos q)/M) spreads ~ +-10 %
        Distribution("link_inertia_kg_m2", "lognormal", sigma=0.2),
        Distribution("stiffness_nm_per_rad", "normal", sigma=0.1, clip=0.3),
        Distribution("viscous_friction_nm_s_per_rad", "uniform", lo=0.5, hi=1.5),
        Distribution("coulomb_friction_nm", "uniform", lo=0.5, hi=1.5),
        Distribution("encoder_noise_counts", "uniform_abs", table="rig", lo=0.0, hi=2.0),
    ),
    "arm2": (
        # masses: link 1's mass scales a and g1; link 2's (with its payload) scales b, c and g2
        Distribution("base_inertia_kg_m2", "factor", lo=0.85, hi=1.15, group="mass_1"),
        Distribution("gravity_1_nm", "factor", lo=0.85, hi=1.15, group="mass_1"),
        Distribution("coupling_inertia_kg_m2", "factor", lo=0.8, hi=1.2, group="mass_2"),
        Distribution("distal_inertia_kg_m2", "factor", lo=0.8, hi=1.2, group="mass_2"),
        Distribution("gravity_2_nm", "factor", lo=0.8, hi=1.2, group="mass_2"),
        Distribution("viscous_1_nm_s_per_rad", "uniform", lo=0.5, hi=1.5),
        Distribution("viscous_2_nm_s_per_rad", "uniform", lo=0.5, hi=1.5),
    ),
}


def _rng(seed: int, index: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))


def run_seed(seed: int, index: int) -> int:
    """The rig seed (``[run] seed``: encoder noise) of run *index* of a sweep seeded *seed*."""
    return int(np.random.SeedSequence(seed, spawn_key=(index,)).generate_state(1, np.uint32)[0])


def draw(plant: str, nominal: dict[str, Any], seed: int, index: int) -> dict[str, float]:
    """The drawn values of run *index*: ``{key: value}`` for every distribution of *plant*.

    :param nominal: the plant's table (``[rig.<plant>]``) merged with ``[rig]``'s keys.
    :raises ValueError: for a plant without distributions (the sweep is specific to the papers'
        plants; a plug-in law on one of them draws that plant's).
    """
    if plant not in DISTRIBUTIONS:
        raise ValueError(f"plant {plant!r} has no sweep distributions (canrig sweep: {', '.join(DISTRIBUTIONS)} only)")
    rng = _rng(seed, index)
    groups: dict[str, float] = {}
    out: dict[str, float] = {}
    for d in DISTRIBUTIONS[plant]:
        base = float(nominal[d.key]) if d.kind != "uniform_abs" else 0.0
        if d.kind == "lognormal":
            v = base * math.exp(d.sigma * rng.standard_normal())
        elif d.kind == "normal":
            v = base * (1.0 + min(d.clip, max(-d.clip, d.sigma * rng.standard_normal())))
        elif d.kind == "uniform":
            v = base * rng.uniform(d.lo, d.hi)
        elif d.kind == "uniform_abs":
            v = float(rng.uniform(d.lo, d.hi))
        else:
            if d.group not in groups:
                groups[d.group] = float(rng.uniform(d.lo, d.hi))
            v = base * groups[d.group]
        out[d.key] = float(v)
    return out


def link_frequency_rad_s(params: dict[str, Any], q: float) -> float:
    """The SEA link's frequency with the motor held, ``sqrt((K + G cos q) / M)`` (rad/s)."""
    return math.sqrt(
        (params["stiffness_nm_per_rad"] + params["gravity_nm"] * math.cos(q)) / params["link_inertia_kg_m2"]
    )
