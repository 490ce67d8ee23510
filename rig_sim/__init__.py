"""The virtual rig: a CiA 402-like drive, its encoders and the physics behind them.

Data flow, one module per step: a SYNC frame arrives at the drives' CANopen stack
(:mod:`canrig.rig_sim.node`), the physics world (:mod:`canrig.rig_sim.world`) advances over the last
period with the latched torque (:mod:`canrig.rig_sim.integrate`, :mod:`canrig.rig_sim.plants`), the
drive latches the newest command (:mod:`canrig.rig_sim.drive`), the encoders are sampled
(:mod:`canrig.rig_sim.encoders`) and the frames go out (:mod:`canrig.rig_sim.frames`), their values
read from the rig state (:mod:`canrig.rig_sim.state`, :mod:`canrig.rig_sim.pdosource`).
:mod:`canrig.rig_sim.service` is the thin layer that moves frames between a python-can bus and the
node. Any class that keeps the plant protocol (:mod:`canrig.rig_sim.plants.protocol`) is a plant:
canrig's own two and plug-ins alike.

``rig_sim`` never imports ``firmware_py``: the DBC (package :mod:`dbc`) is their only contract.
"""
