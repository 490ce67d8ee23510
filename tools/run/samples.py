"""The per-tick samples of a run, streamed to disk as the run goes, in bounded memory.

The loop appends one row (a tuple of numbers, :attr:`LoopResult.columns`) per tick.
:class:`SampleStream` keeps at most :attr:`SampleStream.chunk_rows` of them in memory: every full
chunk goes to a binary spill file beside the run folder's ``samples.csv`` (``.samples.f64``: rows
of little-endian float64, row-major, each row packed by one :class:`struct.Struct` call as it
arrives) and is dropped. Everything made from the samples afterwards
reads the spill file back in chunks: ``samples.csv`` (same text as before: ``%.10g`` per value),
the metrics (:func:`canrig.tools.run.metrics.joint_metrics_chunked`) and ``plot.png``
(:func:`canrig.tools.run.plots.plot_run`, min/max-decimated when the run is long). So a run's peak
memory does not grow with its duration. The spill file (``.samples.f64`` in the run folder) is
removed when the stream is garbage-collected or the process exits, so ``LoopResult.rows`` stays
readable (``np.asarray(result.rows)``, iteration) as long as somebody holds the result.

float64 holds every value a row carries exactly (floats, counters, booleans), so the CSV text and
the metrics are the same as from the rows themselves.
"""

from __future__ import annotations

import contextlib
import csv
import os
import struct
import weakref
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

__all__ = ["SampleStream"]


class SampleStream:
    """Rows in, chunks of a spill file out.

    :param spill: the binary spill file (created, truncated).
    :param columns: the column names (one value per column in every row).
    :param chunk_rows: rows kept in memory before they go to disk.
    """

    def __init__(self, spill: str | Path, columns: Sequence[str], chunk_rows: int = 4096) -> None:
        self.path = Path(spill)
        self.columns = tuple(columns)
        self.chunk_rows = max(1, chunk_rows)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "wb")  # noqa: SIM115 - open until close(), the run's lifetime
        self._pack = struct.Struct(f"<{len(self.columns)}d").pack
        self._buf: list[bytes] = []
        self._on_disk = 0
        # the spill file goes when the stream does (or at exit): readable as long as it is referenced
        self._finalizer = weakref.finalize(self, _remove, self._fh, self.path)

    # -- the loop's side: list-like ---------------------------------------------------------
    def append(self, row: tuple) -> None:
        """One tick's row (numbers, one per column).

        :raises struct.error: for a row of the wrong length or with a value that is not a number.
        """
        buf = self._buf
        buf.append(self._pack(*row))
        if len(buf) >= self.chunk_rows:
            self._spill()

    def __len__(self) -> int:
        return self._on_disk + len(self._buf)

    def __bool__(self) -> bool:
        return len(self) > 0

    def _spill(self) -> None:
        buf = self._buf
        if not buf:
            return
        self._fh.write(b"".join(buf))
        self._on_disk += len(buf)
        buf.clear()

    def close(self) -> None:
        """Everything to disk (idempotent; the stream can still be read)."""
        if self._fh.closed:
            return
        self._spill()
        self._fh.close()

    # -- reading back -----------------------------------------------------------------------
    def chunks(self, rows: int = 65536) -> Iterator[np.ndarray]:
        """The samples as float64 arrays of at most *rows* rows each, in order."""
        self.close()
        width = len(self.columns)
        if not width or not self._on_disk:
            return
        with open(self.path, "rb") as fh:
            while True:
                a = np.fromfile(fh, dtype="<f8", count=rows * width)
                if not a.size:
                    return
                yield a.reshape(-1, width)

    def __iter__(self) -> Iterator[tuple[float, ...]]:
        """Row by row, as tuples of floats."""
        for chunk in self.chunks():
            for row in chunk.tolist():
                yield tuple(row)

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        a = self.array()
        return a if dtype is None else a.astype(dtype)

    def array(self) -> np.ndarray:
        """All samples at once (for short runs and tests)."""
        parts = list(self.chunks())
        if not parts:
            return np.zeros((0, len(self.columns)))
        return np.concatenate(parts)

    def write_csv(self, path: str | Path) -> None:
        """``samples.csv``: the header, then every row with ``%.10g`` per value."""
        with open(path, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(self.columns)
            for chunk in self.chunks(16384):
                w.writerows([f"{v:.10g}" for v in row] for row in chunk.tolist())

    def discard(self) -> None:
        """Remove the spill file now (the stream cannot be read any more)."""
        self._finalizer()


def _remove(fh: BinaryIO, path: Path) -> None:
    fh.close()
    with contextlib.suppress(FileNotFoundError):
        os.unlink(path)
