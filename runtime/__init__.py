"""What both nodes run on, besides the bus contract: the plumbing the controller and the rig share.

- :mod:`canrig.runtime.errors` — the exception root :class:`~canrig.runtime.errors.CanrigError`;
- :mod:`canrig.runtime.faults` — the one fault record, from where a fault is raised to
  ``metrics.json``, ``rig-metrics.json`` and replay;
- :mod:`canrig.runtime.configfile` — TOML tables bound to frozen parameter dataclasses, with errors
  that name file, line and key;
- :mod:`canrig.runtime.rt` — SCHED_FIFO for the controller, the rig and the bus server;
- :mod:`canrig.runtime.faultbus` — seeded fault injection, a :class:`can.BusABC` wrapper.

``canrig.dbc`` holds the contract (what is on the wire); this package holds how a node is run. It
imports nothing of ``firmware_py``, ``rig_sim`` or ``tools``; only :mod:`~canrig.runtime.faultbus`
uses the contract (the codec, to know which frames it may corrupt).
"""
