"""The physics the rig's drives act on: the plant's state, its integration up to each SYNC time, and
the encoders sampled there.

The world knows nothing of CAN: the drives' CANopen stack (:class:`~canrig.rig_sim.node.RigNode`)
hands it the torques latched at the previous SYNC and the SYNC periods elapsed; the world advances
the plant over exactly that time (zero-order hold on the torques, RK4 in equal sub-steps) and samples
each drive's encoders at the new SYNC time. Time is the SYNC count times the cycle period: the world
never reads a clock, and its random numbers (parameter spread at start-up, encoder noise) come from
one RNG seeded with ``run.seed``.
"""

from __future__ import annotations

import dataclasses
import random
from collections.abc import Sequence
from typing import Any

from canrig.rig_sim.config import RigSetup
from canrig.rig_sim.integrate import integrate
from canrig.rig_sim.plants import default_substeps, make_plant
from canrig.runtime.seeds import run_seeds

__all__ = ["PlantWorld"]


def _perturbed(params: Any, fields: tuple[str, ...], spread: float, rng: random.Random) -> Any:
    """*params* with each named field scaled by 1 + spread * U(-1, 1) (seeded)."""
    if spread == 0.0 or params is None:
        return params
    changes = {f: getattr(params, f) * (1.0 + spread * rng.uniform(-1.0, 1.0)) for f in fields}
    return dataclasses.replace(params, **changes)


class PlantWorld:
    """One plant, its state and its encoders, advanced SYNC period by SYNC period.

    :param setup: the plant, its parameters (scaled by ``rig.param_spread`` from the seeded RNG),
        sub-steps and encoder noise.
    """

    def __init__(self, setup: RigSetup) -> None:
        self.setup = setup
        #: The rig's one RNG (``run.seed``): the parameter spread at start-up, then the encoder noise.
        self.rng = random.Random(run_seeds(setup.seed).rig)
        params = _perturbed(
            setup.plant_params, getattr(setup.plant_params, "UNCERTAIN", ()), setup.rig.param_spread, self.rng
        )
        self.plant = make_plant(setup.plant, params)
        #: A plant's own unrolled RK4 (identical arithmetic, faster), if it has one; ``None``: the
        #: generic :func:`~canrig.rig_sim.integrate.integrate` on ``plant.derivatives``.
        self.advance = getattr(self.plant, "advance", None)
        self._auto_substeps = setup.rig.substeps == 0 or setup.substeps_auto
        self._noise = setup.rig.encoder_noise_counts
        #: The plant's state (its own units; see the plant's docstring).
        self.x: list[float] = self.plant.initial_state()
        #: SYNC periods elapsed since the first SYNC.
        self.periods = 0
        #: RK4 sub-steps taken so far.
        self.physics_steps = 0
        self.period_s = setup.period_s
        self.substeps = setup.rig.substeps
        #: Per drive node: the encoder counts sampled at the last SYNC (motor first).
        self.counts: dict[int, list[int]] = {n: [0, 0] for n in self.plant.node_ids}

    @property
    def node_ids(self) -> tuple[int, ...]:
        """The drive nodes the plant needs, one torque input each (in input order)."""
        ids: tuple[int, ...] = self.plant.node_ids
        return ids

    @property
    def t(self) -> float:
        """World time (s): SYNC periods elapsed times the period."""
        return self.periods * self.period_s

    def set_period(self, period_s: float) -> None:
        """The cycle period the bus configured (s); the plant's default sub-steps follow it."""
        self.period_s = period_s
        self.substeps = self.setup.rig.substeps
        if self._auto_substeps:
            self.substeps = default_substeps(self.setup.plant, period_s)

    def step(self, torques_nm: Sequence[float], elapsed: int) -> None:
        """Advance over *elapsed* SYNC periods with *torques_nm* (one per node, Nm) held."""
        if self.advance is not None:
            self.x = self.advance(self.x, torques_nm, elapsed * self.period_s, elapsed * self.substeps)
        else:
            self.x = integrate(
                self.plant.derivatives, self.t, self.x, torques_nm, elapsed * self.period_s, elapsed * self.substeps
            )
        self.physics_steps += elapsed * self.substeps
        self.periods += elapsed

    def sample(self) -> dict[int, list[int]]:
        """Sample every drive's encoders now (with the configured noise): :attr:`counts`."""
        angles = self.plant.sensor_angles(self.x)
        noise, rng, counts = self._noise, self.rng, self.counts
        for n, node_angles, encs in zip(self.plant.node_ids, angles, self.plant.encoders):
            counts[n] = [enc.counts(a, noise, rng) for enc, a in zip(encs, node_angles)]
        return counts
