"""What the drives' objects read: the rig state the node owns and the PDO sources read.

:class:`~canrig.rig_sim.node.RigNode` (the drives' CANopen stack) keeps it current; the TPDOs and
the live objects of the object dictionaries (:mod:`canrig.rig_sim.pdosource`) read it and nothing
else of the node. Every container is created once and updated in place, so a reader bound to one
sees every change.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from canrig.rig_sim.drive import Drive
from canrig.rig_sim.od import DriveDictionary

__all__ = ["RigState"]


@dataclass(eq=False)
class RigState:
    """The state behind every drive's objects, per drive node."""

    #: The drives' CiA 402 state machines and torques (replaced per node on an NMT reset).
    drives: dict[int, Drive]
    #: Encoder counts sampled at the last SYNC, motor first (the world's, shared).
    counts: dict[int, list[int]]
    #: Encoders each drive reads (1: motor or joint; 2: motor and load).
    encoders: dict[int, int]
    #: The object dictionaries (filled once the node has built them).
    od: dict[int, DriveDictionary] = field(default_factory=dict)
    #: Nm per thousandth of the rated torque 0x6076, as the master wrote it.
    nm_per_permille: dict[int, float] = field(default_factory=dict)
    #: Error register 0x1001.
    error_register: dict[int, int] = field(default_factory=dict)
    #: Error history 0x1003, newest first.
    error_history: dict[int, list[int]] = field(default_factory=dict)
    #: Counter of the last SYNC received (1..240; 0: none since power-on, NMT reset or NMT start).
    last_counter: int = 0

    def __post_init__(self) -> None:
        for n in self.drives:
            self.error_register.setdefault(n, 0)
            self.error_history.setdefault(n, [])
