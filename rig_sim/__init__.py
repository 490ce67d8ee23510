"""The virtual rig: a CiA 402-like drive, its encoders and the physics behind them.

Data flow, one module per step: a SYNC frame arrives (:mod:`rig_sim.node`), the physics advances
over the last period with the latched torque (:mod:`rig_sim.integrate`, :mod:`rig_sim.plants`), the
drive latches the newest command (:mod:`rig_sim.drive`), the encoders are sampled
(:mod:`rig_sim.encoders`) and the frames go out (:mod:`rig_sim.frames`). :mod:`rig_sim.service` is
the thin layer that moves frames between a python-can bus and the node.

``rig_sim`` never imports ``firmware_py``: the DBC (package :mod:`dbc`) is their only contract.
"""
