"""System identification of the SEA link's vibration mode from bus traffic (``canrig identify``).

Pure analysis, no bus and no clock: :mod:`~canrig.tools.identify.series` decodes a trace through
the DBC into per-tick samples, :mod:`~canrig.tools.identify.fit` estimates the link's natural
frequency and damping ratio with confidence intervals, :mod:`~canrig.tools.identify.physical`
derives the SEA's stiffness and link inertia where the data determines them,
:mod:`~canrig.tools.identify.tuning` turns the estimate into planner settings, and
:mod:`~canrig.tools.identify.output` writes ``identify.json``, ``identified.toml`` and the plot
(:mod:`~canrig.tools.identify.plot`).
The experiment itself is a normal run of the firmware's ``identify`` law
(:mod:`canrig.firmware_py.plan.excitation`); the command is :mod:`canrig.tools.cli.identify`.
"""
