"""``canrig monitor``: a live view of a running loop on any python-can bus, as a listener only.

:mod:`~canrig.tools.monitor.state` decodes what it hears through the DBC (pure, no bus, no clock:
time comes from the frames' time stamps); :mod:`~canrig.tools.monitor.views` renders it as text
lines or a rich terminal view, :mod:`~canrig.tools.monitor.liveplot` as a matplotlib animation;
:mod:`~canrig.tools.monitor.listen` is the thin I/O layer (the bus, the optional trace file, when to
stop). ``python -m canrig.tools.monitor`` is the same as ``canrig monitor``.
"""
