"""Bus traces: recording (the recorder and its writer process), the file formats and their one
suffix table, reading any python-can format back as frames, and the digest that identifies a trace."""
