"""One run and its folder: the run's configuration, the one lockstep wiring
(:mod:`~canrig.tools.run.lockstep`, which ``canrig run``, ``sweep``, ``bench`` and ``report`` share),
the in-process rig, the session that wires controller, rig and bus in every topology, its samples,
metrics and plots, the child processes it starts and the Ctrl-C guard."""
