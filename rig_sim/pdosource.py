"""Where the values of the drive's objects come from: the drive's state, the encoders, the SYNC
(all read from the :class:`~canrig.rig_sim.state.RigState` the node owns).

The same sources serve two readers: a TPDO (:class:`TxPdo`, built once per mapping, one small
function per mapped object so a frame costs a tuple and one compiled encode) and an SDO upload of
a live object (:func:`live_objects`: 0x6041 statusword, 0x6064 position, 0x6077 torque ...).
Torques count thousandths of the rated torque 0x6076 (CiA 402): the drive converts with the
rated torque the master wrote.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import can

from canrig.rig_sim.pdo import Layout
from canrig.rig_sim.state import RigState

__all__ = ["TxPdo", "live_objects", "tx_pdo"]

#: A source: ``(counts of this node sampled at this SYNC (or None), SYNC counter) -> raw value``.
Source = Callable[[Any, int], int]

_INT16 = 32767


def _permille(torque_nm: float, nm_per_permille: float) -> int:
    raw = round(torque_nm / nm_per_permille)
    return max(-_INT16 - 1, min(_INT16, raw))


def _sources(rig: RigState, n: int) -> dict[tuple[int, int], Source]:
    drives = rig.drives
    return {
        (0x6064, 0): lambda c, k: (c if c is not None else rig.counts[n])[0],
        (0x2F04, 0): lambda c, k: (c if c is not None else rig.counts[n])[0],
        (0x2242, 0): lambda c, k: _second(c if c is not None else rig.counts[n]),
        (0x2F03, 0): lambda c, k: _second(c if c is not None else rig.counts[n]),
        (0x2F01, 0): lambda c, k: k,
        (0x6041, 0): lambda c, k: drives[n].statusword,
        (0x603F, 0): lambda c, k: drives[n].error_code,
        (0x6077, 0): lambda c, k: _permille(drives[n].torque_nm, rig.nm_per_permille[n]),
        (0x6071, 0): lambda c, k: _permille(drives[n].command_nm, rig.nm_per_permille[n]),
        (0x6061, 0): lambda c, k: int(rig.od[n].local.object_dictionary[0x6060].decode_raw(_stored(rig, n, 0x6060))),
        (0x1001, 0): lambda c, k: rig.error_register[n],
        # the power stage (rig_sim/power.py): current in per mille of 0x6075, I²t used in per mille
        (0x6078, 0): lambda c, k: _permille(drives[n].stage.current_a, int(rig.od[n].get(0x6075)) / 1e6),
        (0x2F21, 0): lambda c, k: round(1000 * drives[n].stage.i2t_used),
    }


def _stored(rig: RigState, n: int, index: int) -> bytes:
    return bytes(rig.od[n].local.get_data(index, 0))


def _second(counts: list[int]) -> int:
    return counts[1] if len(counts) > 1 else 0


def live_objects(rig: RigState, n: int) -> dict[tuple[int, int], Callable[[], int]]:
    """Read callbacks of node *n*'s live objects, for its object dictionary."""

    def now(src: Source) -> Callable[[], int]:
        return lambda: src(None, rig.last_counter)

    def entry(sub: int) -> Callable[[], int]:
        return lambda: history[sub - 1] if sub <= len(history) else 0

    out = {key: now(src) for key, src in _sources(rig, n).items()}
    del out[(0x6071, 0)]  # the target torque reads back what was written
    history = rig.error_history[n]
    out[(0x1003, 0)] = lambda: len(history)
    for sub in range(1, 5):
        out[(0x1003, sub)] = entry(sub)
    return out


class TxPdo:
    """One TPDO ready to send: its layout and a source per mapped object.

    The value tuple is built by one small generated function (as the DBC's codecs are generated):
    the encoder counts and the SYNC counter are read directly, every other object through its
    source. This keeps the per-SYNC cost of a feedback PDO at one call, one tuple, one encode.
    """

    __slots__ = ("cob_id", "encode", "every", "layout", "node", "values")

    def __init__(self, layout: Layout, sources: tuple[Source, ...], direct: tuple[str | None, ...]) -> None:
        self.layout = layout
        self.node = layout.node
        self.cob_id = layout.cob_id
        self.encode = layout.codec.encode
        #: Sent on every ``every``-th SYNC (synchronous transmission types 1..240; 0: never on SYNC).
        self.every = layout.trans_type if 1 <= layout.trans_type <= 240 else 0
        exprs = [d if d is not None else f"_s{i}(c, k)" for i, d in enumerate(direct)]
        ns: dict[str, Any] = {f"_s{i}": src for i, src in enumerate(sources)}
        exec(f"def values(c, k):\n    return ({', '.join(exprs)},)\n", ns)
        self.values: Callable[[Any, int], tuple[int, ...]] = ns["values"]

    def frame(self, counts: Any, counter: int) -> can.Message:
        """The PDO for *counts* (this SYNC's samples; ``None``: the last ones) and SYNC *counter*."""
        return can.Message(
            arbitration_id=self.cob_id, data=self.encode(self.values(counts, counter)), is_extended_id=False
        )


#: Objects a feedback PDO reads straight from this SYNC's samples (``c``) or counter (``k``).
_DIRECT = {(0x6064, 0): "c[0]", (0x2F04, 0): "c[0]", (0x2F01, 0): "k"}


def tx_pdo(rig: RigState, layout: Layout) -> TxPdo:
    """A :class:`TxPdo` for *layout*; an object without a live source sends its stored value."""
    table = _sources(rig, layout.node)
    od = rig.od[layout.node]
    two = rig.encoders[layout.node] > 1
    feedback = not layout.carries_statusword  # always given this SYNC's counts
    picked = []
    direct: list[str | None] = []
    for key in layout.keys:
        src = table.get(key)
        if src is None:
            index, sub = key
            src = lambda c, k, index=index, sub=sub: int(od.get(index, sub))  # noqa: E731
        picked.append(src)
        fast = _DIRECT.get(key)
        if key in ((0x2242, 0), (0x2F03, 0)):
            fast = "c[1]" if two else "0"
        direct.append(fast if feedback or fast == "k" else None)
    return TxPdo(layout, tuple(picked), tuple(direct))
