"""The joint controller, written the way embedded firmware is written.

Data flow, one module per step: frame in -> decode (:mod:`firmware_py.decode`) -> counts to
radians (:mod:`firmware_py.feedback`) -> estimate (:mod:`firmware_py.estimate`) -> plan
(:mod:`firmware_py.plan`) -> law (:mod:`firmware_py.laws`) -> limit (:mod:`firmware_py.limit`) ->
supervise (:mod:`firmware_py.supervisor`) -> encode (:mod:`firmware_py.encode`) -> frame out.
:mod:`firmware_py.apps` composes those per plant and law; :mod:`firmware_py.loop` is the thin I/O
layer that runs them at a fixed rate on a python-can bus.

``firmware_py`` never imports ``rig_sim``: the DBC (package :mod:`dbc`) is their only contract.
"""
