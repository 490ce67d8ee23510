"""candump lines of a whole batch of plain frames at once, with numpy: the trace writer's fast path.

The trace writer process (:mod:`canrig.tools.trace.writer`) receives each batch as the bytes
``trace_digest`` is made of (per frame 4 big-endian id bytes, the DLC, the data) and a byte per
frame for direction and data length. Rebuilding a frame object per frame and formatting it in
Python costs some 2 us a frame; here a batch of plain frames (standard ids, classic data frames)
is formatted without a Python step per frame: the ids, lengths and data are read out of the
bytes as arrays, and the stamp's digits, the id's hex digits, the data's hex digits
(``binascii.hexlify`` of the batch's data at once) and the direction are laid out as rows of a
byte array, padding masked out. No library formats candump text from arrays; this does, byte for
byte as python-can's :class:`can.CanutilsLogWriter` writes it (tests/test_trace_writer.py
compares the two, and with the recorder's own per-frame formatter, over many rates and patterns).

Stamps. In simulated time a SYNC is stamped ``syncs x period`` and every other frame 1 us after
the frame before it, the recorder's own rule (:class:`_TimeText`, below): when
``x = t x 1e6`` of a SYNC's stamp is within :data:`ANCHOR_TOLERANCE_US` of an integer ``n``, its
``%f`` text is ``n`` microseconds, and the k-th frame after it ``n + k`` (the float additions of
1e-6 drift by less than 1e-5 us per frame below :data:`MAX_TIME_S`). A batch where that cannot
be proven (a SYNC's stamp too near a half microsecond, a SYNC within 2 us of the frame before
it, simulated time past :data:`MAX_TIME_S`, a frame that is not plain) is not formatted here:
:meth:`CandumpBatch.lines` returns ``None`` and the recorder formats it frame by frame.
"""

from __future__ import annotations

import binascii
from dataclasses import dataclass

import numpy as np

__all__ = ["ANCHOR_TOLERANCE_US", "MAX_RUN", "MAX_TIME_S", "Batch", "CandumpBatch"]

#: "000" .. "999"
_DIGITS3 = tuple(f"{i:03d}" for i in range(1000))


class _TimeText:
    """candump time stamps (``%f``: six decimals, correctly rounded) without formatting a float
    for every frame.

    Frames after the first of a tick are stamped ``last + 1e-6`` (simulated time, never earlier
    than the frame before plus 1 us). If ``x = t * 1e6`` of the last formatted stamp ``t`` is
    within 0.25 of an integer, its text is that integer of microseconds, and the text of
    ``t + 1e-6`` is that integer plus one: the float additions stay within 1e-9 us of
    ``x + 1`` (for ``t < 1e6`` s and the 998 steps at most before the next float is formatted),
    so no rounding of the sixth decimal can differ. A stamp near a half microsecond (a rate
    such as 128 Hz, whose period is 7812.5 us) keeps being formatted from its float.
    tests/test_recorder_fast.py compares the two for every rate and frame pattern it tries.
    """

    @staticmethod
    def split(t: float, text: str) -> tuple[str | None, int]:
        """(head, low) of the formatted stamp *text* of *t*, or (None, 0) when it is not safe to
        count on from it."""
        x = t * 1e6
        n = round(x)
        if not 0.0 <= t < 1e6 or abs(x - n) > 0.25:
            return None, 0
        return text[:-3], n % 1000


#: A SYNC's stamp, in us, must be this near an integer (the per-frame loop re-anchors its
#: count on a float within 0.25 us; this leaves room for the drift of the frames after it).
ANCHOR_TOLERANCE_US = 0.18
#: Simulated time this batch formatter covers, s (the float step there is 1.5e-5 us).
MAX_TIME_S = 1e5
#: At most this many frames after a SYNC in a batch (their stamps' drift stays under 0.04 us). Frames
#: before a batch's first SYNC count on from the last stamp only while that float is within
#: ``ANCHOR_TOLERANCE_US + 0.02`` us of its integer.
MAX_RUN = 5000

_HEX = np.frombuffer(b"0123456789ABCDEF", np.uint8)
_D3 = np.frombuffer("".join(f"{i:03d}" for i in range(1000)).encode(), np.uint8).reshape(1000, 3)
_RT = np.frombuffer(b"RT", np.uint8)  # received, sent
_IDS = np.arange(2048)


@dataclass(frozen=True)
class Batch:
    """One batch, formatted."""

    #: the candump lines, concatenated
    text: str
    #: frames in the batch
    frames: int
    #: frames per id
    counts: dict[int, int]
    #: SYNC frames in the batch
    syncs: int
    #: the last frame's stamp, integer microseconds
    last_us: int
    #: frames after the batch's last SYNC (all of them, when it has none)
    after_last_sync: int


class CandumpBatch:
    """Formats batches for one channel.

    :param channel: the channel name written into every line (ASCII, no spaces).
    :param sync_id: the SYNC frame's id (stamped from the SYNC count).
    :raises ValueError: for a channel that is not printable ASCII without spaces.
    """

    #: Batches smaller than this go to the per-frame loop (array calls cost a few us each).
    min_frames = 64

    def __init__(self, channel: str, sync_id: int) -> None:
        if not channel.isascii() or not channel.isprintable() or " " in channel or not channel:
            raise ValueError(f"channel {channel!r}: must be printable ASCII without spaces")
        text = f") {channel} ".encode()
        #: per 11-bit id: ``) <channel> XXX#``
        seg = np.empty((2048, len(text) + 4), np.uint8)
        seg[:, : len(text)] = np.frombuffer(text, np.uint8)
        seg[:, -4] = _HEX[(_IDS >> 8) & 0xF]
        seg[:, -3] = _HEX[(_IDS >> 4) & 0xF]
        seg[:, -2] = _HEX[_IDS & 0xF]
        seg[:, -1] = ord("#")
        self._seg = seg
        self.sync_id = sync_id

    def lines(
        self, frame_bytes: bytes, meta: bytes, syncs: int, period_s: float, last_t: float, last_us: int | None
    ) -> Batch | None:
        """The batch (its frame bytes and meta bytes, as the writer's stream carries them), or
        ``None`` when it must go frame by frame.

        :param syncs: SYNC frames stamped before this batch (the next SYNC is stamped
            ``syncs x period_s``).
        :param period_s: the SYNC period, s.
        :param last_t: the stamp of the frame before the batch, s, as the recorder holds it.
        :param last_us: that stamp's text in integer us, or ``None`` when it is not known to be
            one (then only a batch that opens with a SYNC is formatted here).
        """
        n = len(meta)
        if n < self.min_frames:
            return None
        m = np.frombuffer(meta, np.uint8)
        if bool((m == 0x7F).any()):  # a frame that is not plain
            return None
        lens = (m & 0x7F).astype(np.intp)
        if int(lens.max()) > 8:
            return None
        raw = np.frombuffer(frame_bytes, np.uint8)
        at = np.cumsum(lens + 5) - (lens + 5)  # each frame's first byte
        if int(at[-1] + 5 + lens[-1]) != len(raw):
            return None
        if bool(raw[at].any()) or bool(raw[at + 1].any()):  # ids above 0xFFFF: not standard ids
            return None
        fa = raw[at + 2].astype(np.intp) << 8 | raw[at + 3]
        if int(fa.max()) > 0x7FF:
            return None
        pos = np.arange(n)
        stamps = self._stamps(fa, pos, syncs, period_s, last_t, last_us)
        if stamps is None:
            return None
        us, nsync, after = stamps
        starts = np.cumsum(lens) - lens
        data = raw[np.repeat(at + 5 - starts, lens) + np.arange(int(lens.sum()))]
        text = self._text(m >> 7, fa, lens, pos, us, data.tobytes())
        per_id = np.bincount(fa, minlength=1)
        seen = np.flatnonzero(per_id)
        return Batch(text, n, dict(zip(seen.tolist(), per_id[seen].tolist())), nsync, int(us[-1]), after)

    def _stamps(
        self, fa: np.ndarray, pos: np.ndarray, syncs: int, period_s: float, last_t: float, last_us: int | None
    ) -> tuple[np.ndarray, int, int] | None:
        """Every frame's stamp in integer us, the SYNC count and the frames after the last SYNC."""
        n = len(pos)
        is_sync = fa == self.sync_id
        sync_pos = np.flatnonzero(is_sync)
        nsync = len(sync_pos)
        first = n if nsync == 0 else int(sync_pos[0])
        if first > 0 and (
            last_us is None
            or abs(last_t * 1e6 - last_us) > ANCHOR_TOLERANCE_US + 0.02
            or last_t >= MAX_TIME_S
            or first > MAX_RUN
        ):
            return None  # frames that go on counting from the batch before: from a known integer only
        if nsync == 0:
            assert last_us is not None  # first == n > 0: refused above when unknown
            return last_us + 1 + pos, 0, n
        t = (syncs + np.arange(nsync)) * period_s  # the floats the recorder computes, syncs * period
        if first == 0 and float(t[0]) < last_t + 1e-6:  # the recorder's own test: a SYNC stamped on
            return None
        x = t * 1e6
        anchor = np.rint(x)
        if float(np.abs(x - anchor).max()) > ANCHOR_TOLERANCE_US or float(t[-1]) >= MAX_TIME_S or float(t[0]) < 0:
            return None
        if first > MAX_RUN or int(np.diff(sync_pos, append=n).max()) > MAX_RUN:
            return None
        anchor_us = anchor.astype(np.int64)
        seg = np.cumsum(is_sync)  # 0 before the first SYNC, i from the i-th on
        anchors = np.concatenate(([0 if last_us is None else last_us], anchor_us))
        origins = np.concatenate(([-1], sync_pos))
        us = anchors[seg] + (pos - origins[seg])
        inner = sync_pos > 0
        gaps = anchor_us[inner] - us[sync_pos[inner] - 1]
        if gaps.size and int(gaps.min()) < 2:  # a SYNC within 2 us of the frame before: the loop decides
            return None
        return us, nsync, n - 1 - int(sync_pos[-1])

    def _text(
        self, tx: np.ndarray, fa: np.ndarray, lens: np.ndarray, pos: np.ndarray, us: np.ndarray, blob: bytes
    ) -> str:
        """``(S.FFFFFF) <channel> XXX#DATA T|R`` lines: a row per frame, padding masked out."""
        n = len(pos)
        sec = us // 1_000_000
        frac = us - sec * 1_000_000
        width = len(str(int(sec.max())))
        c_frac = 2 + width
        c_seg = c_frac + 6
        c_hex = c_seg + self._seg.shape[1]
        hex_width = 2 * int(lens.max())
        c_end = c_hex + hex_width
        row = c_end + 3
        arr = np.empty((n, row), np.uint8)
        keep: np.ndarray | None = None
        arr[:, 0] = ord("(")
        if width == 1:
            arr[:, 1] = sec + 48
        else:
            p = 10 ** np.arange(width - 1, -1, -1)
            arr[:, 1 : 1 + width] = (sec[:, None] // p) % 10 + 48
            keep = np.ones((n, row), bool)
            keep[:, 1:width] = sec[:, None] >= p[:-1]  # no leading zeros
        arr[:, 1 + width] = ord(".")
        ms = frac // 1000
        arr[:, c_frac : c_frac + 3] = _D3[ms]
        arr[:, c_frac + 3 : c_seg] = _D3[frac - ms * 1000]
        arr[:, c_seg:c_hex] = self._seg[fa]
        hexed = np.frombuffer(binascii.hexlify(blob).upper(), np.uint8)
        if int(lens.min()) * 2 == hex_width:
            arr[:, c_hex:c_end] = hexed.reshape(n, hex_width)
        else:
            starts = np.cumsum(lens) - lens
            arr.reshape(-1)[np.repeat(pos * row + c_hex - 2 * starts, 2 * lens) + np.arange(len(hexed))] = hexed
            if keep is None:
                keep = np.ones((n, row), bool)
            keep[:, c_hex:c_end] = np.arange(hex_width) < 2 * lens[:, None]
        arr[:, c_end] = ord(" ")
        arr[:, c_end + 1] = _RT[tx]
        arr[:, c_end + 2] = ord("\n")
        return (arr.tobytes() if keep is None else arr[keep].tobytes()).decode("ascii")
