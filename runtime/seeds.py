"""Every seed of a run, derived from the run's one seed (``[run] seed``, ``canrig run --seed``).

The rig's RNG (encoder noise, plant spread) and the two fault injectors (:mod:`canrig.runtime.faultbus`,
one per side) each draw from a stream of their own, so that adding a fault on one side changes
nothing of what the other side or the rig draws. :func:`run_seeds` is the one place the rule is
written: ``canrig run`` (in-process rig, rig process, the controller's injector), the standalone rig
(``python -m canrig.rig_sim``) and the rig replay (``canrig replay --rig``), which must draw the
same faults as the run it replays, all take their seeds from it.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["RunSeeds", "run_seeds"]


@dataclass(frozen=True)
class RunSeeds:
    """The seeds of one run."""

    #: The rig's RNG (encoder noise, parameter spread): the run's seed itself.
    rig: int
    #: The rig side's fault injector (frames the rig sends): 2 seed + 1.
    rig_faults: int
    #: The controller side's fault injector (frames the controller sends): 2 seed + 2.
    ctrl_faults: int


def run_seeds(seed: int) -> RunSeeds:
    """The seeds of a run seeded *seed* (an integer >= 0; odd and even streams never meet).

    :raises ValueError: if *seed* is negative.
    """
    if seed < 0:
        raise ValueError(f"seed = {seed}: must be >= 0")
    return RunSeeds(rig=seed, rig_faults=2 * seed + 1, ctrl_faults=2 * seed + 2)
