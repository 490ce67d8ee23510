"""The joint controller, written the way embedded firmware is written.

Data flow, one module per step: frame in -> decode (:mod:`canrig.firmware_py.decode`) -> counts to
radians (:mod:`canrig.firmware_py.feedback`) -> estimate (:mod:`canrig.firmware_py.estimate`) -> plan
(:mod:`canrig.firmware_py.plan`) -> law (:mod:`canrig.firmware_py.laws`) -> limit (:mod:`canrig.firmware_py.limit`) ->
supervise (:mod:`canrig.firmware_py.supervisor`) -> encode (:mod:`canrig.firmware_py.encode`) -> frame out.
:mod:`canrig.firmware_py.apps` composes those per plant and law; :mod:`canrig.firmware_py.loop` is the thin I/O
layer that runs them at a fixed rate on a python-can bus.

``firmware_py`` never imports ``rig_sim``: the DBC (package :mod:`dbc`) is their only contract.
"""
