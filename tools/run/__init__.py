"""One run and its folder: the session that wires controller, rig and bus, the run's configuration,
its samples, metrics and plots, the child processes it starts and the Ctrl-C guard."""
