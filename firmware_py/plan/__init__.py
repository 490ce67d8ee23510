"""Reference trajectories: the base motor trajectory and the shapers that filter it."""
