"""The drive's PDOs as their mapping records say: layouts read with ``canopen.pdo``, compiled codecs.

When a node enters OPERATIONAL (and at power-on) the rig reads each RPDO's and TPDO's
communication and mapping records from the node's object dictionary with canopen's own
:class:`canopen.pdo.RPDO`/:class:`~canopen.pdo.TPDO` maps (through the local SDO server, no bus),
and compiles each enabled PDO into a frame codec (:func:`canrig.dbc.compiled.compile_message` on a
cantools message synthesised from the mapping). So what a PDO carries is exactly what 0x1600/0x1A00
hold after the master's writes, at the speed of the DBC's compiled codecs. The CRC object 0x2F02,
when mapped (last, by the mapping rules of :mod:`canrig.rig_sim.od`), becomes the codec's ``crc``
signal: sealed on transmit, checked on receipt.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from canrig.dbc.compiled import compile_message
from canrig.dbc.message_codec import MessageCodec
from canrig.rig_sim.od import CRC_OBJECT, DriveDictionary

__all__ = ["Layout", "read_layouts"]

STATUSWORD = (0x6041, 0)
CONTROLWORD = (0x6040, 0)
TARGET_TORQUE = (0x6071, 0)


@dataclass(frozen=True)
class Layout:
    """One enabled PDO of one node.

    :ivar kind: ``rpdo`` or ``tpdo``.
    :ivar number: PDO number (1..4).
    :ivar node: the drive node.
    :ivar cob_id: 11-bit identifier.
    :ivar trans_type: CiA 301 transmission type.
    :ivar keys: ``(index, subindex)`` of every mapped object in frame order, the CRC excluded.
    :ivar codec: encodes/decodes the values of :attr:`keys`.
    """

    kind: str
    number: int
    node: int
    cob_id: int
    trans_type: int
    keys: tuple[tuple[int, int], ...]
    codec: MessageCodec

    def position(self, key: tuple[int, int]) -> int | None:
        """Where object *key* sits in the value tuple (``None``: not mapped)."""
        return self.keys.index(key) if key in self.keys else None

    @property
    def carries_statusword(self) -> bool:
        """A TPDO mapping 0x6041 also goes out when the statusword changes."""
        return STATUSWORD in self.keys

    def due(self, sync_index: int) -> bool:
        """Sent at this SYNC (0-based count since the first): synchronous types 1..240."""
        return 1 <= self.trans_type <= 240 and sync_index % self.trans_type == 0


def _codec(
    kind: str, number: int, node: int, cob_id: int, variables: list[Any]
) -> tuple[tuple[tuple[int, int], ...], MessageCodec]:
    from canopen.objectdictionary import SIGNED_TYPES
    from cantools.database.can import Message, Signal

    signals = []
    keys = []
    for var in variables:
        key = (var.index, var.subindex)
        name = "crc" if key == CRC_OBJECT else f"o{var.index:04X}_{var.subindex:02X}"
        if key != CRC_OBJECT:
            keys.append(key)
        signals.append(
            Signal(
                name,
                var.offset,
                var.length,
                byte_order="little_endian",
                is_signed=var.od.data_type in SIGNED_TYPES,
            )
        )
    length = (sum(v.length for v in variables) + 7) // 8
    message = Message(cob_id, f"{kind.upper()}{number}_{node}", length, signals, strict=True)
    return tuple(keys), compile_message(message, "auto")


def read_layouts(od: DriveDictionary) -> list[Layout]:
    """Every enabled RPDO and TPDO of *od*'s node, as its records hold them now."""
    out = []
    for kind, pdo in (("rpdo", od.local.rpdo), ("tpdo", od.local.tpdo)):
        pdo.read(from_od=False)
        for number, pdo_map in sorted(pdo.map.items()):
            variables = list(pdo_map.map)
            if not pdo_map.enabled or not variables:
                continue
            keys, codec = _codec(kind, number, od.node_id, pdo_map.cob_id & 0x7FF, variables)
            out.append(Layout(kind, number, od.node_id, pdo_map.cob_id & 0x7FF, int(pdo_map.trans_type), keys, codec))
    return out
