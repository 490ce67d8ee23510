"""Bus traces: the one suffix registry of their formats (:mod:`~canrig.tools.trace.formats`),
recording (the recorder, the stream to its writer process, the writer process, the batch formatter),
reading any python-can format back as frames, and the digest that identifies a trace."""
