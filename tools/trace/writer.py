"""The trace recorder's writer process: the trace file written beside the loop, on another core.

In lockstep the loop, the rig and the recorder share one thread, and formatting a candump line
(the stamp, the id, the data in hex) costs three times what handing the frame over does. So a
lockstep recorder (:class:`canrig.tools.trace.recorder.TraceRecorder`) keeps in the loop's process
only what it must: the frames' order, the counts and ``trace_digest``; per batch it sends this
process the bytes the digest is computed over, one byte per frame for the direction and the data
length, and the full fields of any frame that is not plain. This process rebuilds the frames and
writes them with the recorder's own formatter, so the file is byte for byte the one the recorder
writes in-process (tests/test_recorder_fast.py compares both with python-can's writer). It is
what a ``candump`` beside the controller is on a real bus: a separate process that only writes.

At the end of the stream this process closes the file and answers with its frame count and
digest, which the recorder checks against its own (:meth:`WriterProcess.finish`). It runs in a
session of its own, so a Ctrl-C at the terminal reaches the run, which then closes the trace, and
not the writer; if the run dies, the writer sees the end of its input, writes what it received
and exits.

Stream (the process's standard input), per batch::

    header   struct "<III": frames, len(frame bytes), len(specials)
    frame bytes  per frame: 4 big-endian id bytes, the DLC, the data (the trace_digest bytes)
    meta     a byte per frame: bit 7 sent by the controller, bits 0-6 the data length;
             0x7F: not plain (extended id, remote, error or FD frame), its fields in specials
    specials pickle of a list of the fields of those frames, in order

Answer (standard output, JSON lines): ``{"ready": true}`` once started (its imports done, the file
open), and at the end ``{"frames": N, "trace_digest": hex, "cpu_s": s,
"frames_cpu_s": s, "frames_at_once": N}`` (its CPU time in all, and from the first frame on; the
frames it formatted a batch at a time, :mod:`canrig.tools.trace.candump_batch`), or
``{"error": "..."}`` (exit status 1).

Run as ``python -m canrig.tools.trace.writer PATH --sim-period-s S [--channel NAME]``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
from pathlib import Path
from typing import Any

from canrig.tools.trace.stream import (
    GATHER,
    HEADER,
    SPECIAL,
    TraceWriterError,
    WriterProcess,
    decode_batch,
    encode_batch,
    read_exact,
    special_fields,
)

# the stream's names, for callers that know them from here (the protocol lives in tools/trace/stream.py)
__all__ = ["GATHER", "HEADER", "SPECIAL", "TraceWriterError", "WriterProcess", "encode_batch", "main", "special_fields"]


def main(argv: list[str] | None = None) -> int:
    """The writer: read batches from standard input until it ends, answer on standard output."""
    ap = argparse.ArgumentParser(prog="python -m canrig.tools.trace.writer", description=__doc__.split("\n")[0])
    ap.add_argument("path", type=Path, help="the trace file to write")
    ap.add_argument("--sim-period-s", type=float, required=True, help="the SYNC period, s")
    ap.add_argument("--channel", default="canrig", help="the channel name written into the trace")
    args = ap.parse_args(argv)
    from canrig.tools.trace.recorder import TraceRecorder

    rec: TraceRecorder | None = None
    plain: list[tuple[bytes, bytes]] = []  # consecutive batches of plain frames, not written yet
    stdin = sys.stdin.buffer
    try:
        rec = TraceRecorder(args.path, sim_period_s=args.sim_period_s, channel=args.channel, process=False)
        sys.stdout.write(json.dumps({"ready": True}) + "\n")  # imported, file open (WriterProcess.wait_ready)
        sys.stdout.flush()
        on_frame = rec.on_frame
        started_cpu_s = time.process_time()  # the interpreter's start and the imports, before any frame

        def write_plain() -> None:
            """The gathered plain batches as one (numpy's calls cost per call, not per frame);
            where that is refused, batch by batch, and a batch refused frame by frame."""
            assert rec is not None
            batches = list(plain)
            plain.clear()
            if len(batches) > 1 and rec.write_plain(b"".join(b for b, _ in batches), b"".join(m for _, m in batches)):
                return
            for frame_bytes, meta in batches:
                if not rec.write_plain(frame_bytes, meta):
                    for msg, tx in decode_batch(frame_bytes + meta, len(meta), len(frame_bytes), 0):
                        on_frame(msg, tx)

        gathered = 0
        while head := stdin.read(HEADER.size):
            if len(head) != HEADER.size:
                raise EOFError("the trace stream ended inside a batch header")
            frames, nbytes, nspecial = HEADER.unpack(head)
            body = read_exact(stdin, nbytes + frames + nspecial)
            if not nspecial:
                plain.append((body[:nbytes], body[nbytes : nbytes + frames]))
                gathered += frames
                if gathered >= GATHER:
                    write_plain()
                    gathered = 0
                continue
            if plain:
                write_plain()
                gathered = 0
            for msg, tx in decode_batch(body, frames, nbytes, nspecial):
                on_frame(msg, tx)
        if plain:
            write_plain()
        rec.close()
        cpu_s = time.process_time()
        answer: dict[str, Any] = {
            "frames": rec.frames,
            "trace_digest": rec.trace_digest,
            "cpu_s": cpu_s,
            "frames_cpu_s": cpu_s - started_cpu_s,
            "frames_at_once": rec.frames_at_once,
        }
        code = 0
    except Exception as exc:  # noqa: BLE001 - reported to the recorder, which raises it
        if rec is not None:
            with contextlib.suppress(Exception):
                if plain:
                    write_plain()  # keep every whole batch that came
                rec.close()
        answer, code = {"error": f"{type(exc).__name__}: {exc}"}, 1
    sys.stdout.write(json.dumps(answer) + "\n")
    sys.stdout.flush()
    return code


if __name__ == "__main__":
    sys.exit(main())
