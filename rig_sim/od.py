"""The object dictionary each rig drive serves, with its SDO server, called synchronously.

One :class:`DriveDictionary` per drive node: a :class:`canopen.LocalNode` built from
``dbc/canrig-drive.eds`` whose SDO server (expedited and segmented transfers, canopen's own
protocol code) is fed from the rig node's frame handling: :meth:`DriveDictionary.sdo_request`
takes one request frame and returns the response frames. The LocalNode is given a "network" that
only collects what the server sends, so no thread and no Notifier is involved and a lockstep run
stays deterministic (the in-process rig is serviced in the controller's thread).

What canopen's LocalNode does not do, this module adds as write and read callbacks (CiA 301 abort
codes, :class:`~canrig.dbc.drive_od.ABORT`): the EDS LowLimit/HighLimit checks, PDO mapping rules
(an entry must be a mappable object of its own length; a PDO's mapping is changed only while the
PDO is disabled and its count is 0; at most 64 bits; the CRC object last, ending a byte; a valid
PDO's identifier cannot change: "cannot be stored in the present device state"), and objects whose
value is the drive's live state (statusword, positions, torque) read through
:attr:`DriveDictionary.live`. As CiA 301 has it, those are the only limits in any NMT state: in
OPERATIONAL a master may set and clear a PDO's valid bit, re-map an invalid PDO (invalidate, count
0, entries, count, validate) and write 0x1005, 0x1006 and 0x1017 (the node takes the new period
from the next SYNC).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import can

from canrig.dbc.drive_od import ABORT

__all__ = ["COUNTER_OBJECT", "CRC_OBJECT", "RIG_WIDE", "DriveDictionary"]

#: canrig's end-to-end objects: the SYNC counter and the CRC-8 byte (manufacturer-specific).
COUNTER_OBJECT = (0x2F01, 0)
CRC_OBJECT = (0x2F02, 0)
#: Objects that are one value for the whole rig (one SYNC, one physics): a write to one node's
#: object is stored in every node's dictionary.
RIG_WIDE = frozenset({0x1006, 0x2F10, 0x2F11})

_COB_INVALID = 0x80000000


class _Collect:
    """The network a LocalNode sends through: frames are kept, in order, for the caller."""

    def __init__(self) -> None:
        self.out: list[can.Message] = []

    def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
        self.out.append(can.Message(arbitration_id=can_id, data=bytes(data), is_extended_id=False))

    def subscribe(self, can_id: int, callback: Callable[..., Any]) -> None:
        """Nothing to subscribe: the rig node routes frames itself."""

    def unsubscribe(self, can_id: int, callback: Callable[..., Any] | None = None) -> None:
        """See :meth:`subscribe`."""


def _abort(code: int) -> Exception:
    from canopen.sdo.exceptions import SdoAbortedError

    err: Exception = SdoAbortedError(code)
    return err


class DriveDictionary:
    """The object dictionary and SDO server of drive *node_id*.

    :param node_id: CANopen node id.
    :param operational: tells whether the node is in OPERATIONAL (communication setup is frozen).
    :param on_write: called as ``on_write(index, subindex, value)`` after a write was accepted and
        stored (the rig node reacts: controlword, cycle period, ...).
    :param locked_period_us: if set, 0x1006 accepts only this value (``canrig rig --rate``).
    """

    def __init__(
        self,
        node_id: int,
        operational: Callable[[], bool],
        on_write: Callable[[int, int, int], None] | None = None,
        locked_period_us: int | None = None,
    ) -> None:
        import canopen

        from canrig.dbc.drive_od import load_od

        self.node_id = node_id
        self.od = load_od(node_id)
        self.local = canopen.LocalNode(node_id, self.od)
        self._net = _Collect()
        self.local.associate_network(self._net)
        # canopen's NMT slave would start a heartbeat thread on a write of 0x1017: the rig
        # produces its heartbeat from the SYNC instead
        self.local._write_callbacks.remove(self.local.nmt.on_write)
        self.local.add_write_callback(self._check_write)
        self.local.add_read_callback(self._read_live)
        self._operational = operational
        self._on_write = on_write
        self.locked_period_us = locked_period_us
        #: ``(index, subindex) -> () -> value``: objects that show the drive's live state.
        self.live: dict[tuple[int, int], Callable[[], int]] = {}
        self._pending: list[tuple[int, int, int]] = []

    # -- the SDO server ---------------------------------------------------------------------
    def sdo_request(self, data: bytes | bytearray) -> list[can.Message]:
        """Serve one SDO request (the 8 data bytes of a 0x600+n frame); return the response frames."""
        self._net.out.clear()
        self._pending.clear()
        self.local.sdo.on_request(0x600 + self.node_id, bytes(data), 0.0)
        out = list(self._net.out)
        self._net.out.clear()
        if self._on_write is not None:
            for index, subindex, value in self._pending:
                self._on_write(index, subindex, value)
        self._pending.clear()
        return out

    # -- local access -----------------------------------------------------------------------
    def get(self, index: int, subindex: int = 0) -> Any:
        """The decoded value of an object (live objects included)."""
        var = self._var(index, subindex)
        return var.decode_raw(self.local.get_data(index, subindex))

    def set(self, index: int, subindex: int, value: Any) -> None:
        """Store *value* without the SDO checks (the drive's own power-on values)."""
        var = self._var(index, subindex)
        self.local.data_store.setdefault(index, {})[subindex] = var.encode_raw(value)

    def reset(self, communication_only: bool) -> None:
        """NMT reset: forget stored values (of 0x1000-0x1FFF only, for reset communication)."""
        for index in list(self.local.data_store):
            if not communication_only or index < 0x2000:
                del self.local.data_store[index]

    def _var(self, index: int, subindex: int) -> Any:
        obj = self.od[index]
        return obj[subindex] if hasattr(obj, "subindices") else obj

    # -- callbacks (canopen calls them from the SDO server) ---------------------------------
    def _read_live(self, index: int, subindex: int, od: Any) -> Any:
        getter = self.live.get((index, subindex))
        return None if getter is None else getter()

    def _check_write(self, index: int, subindex: int, od: Any, data: bytes) -> None:
        value = od.decode_raw(data)
        if isinstance(value, int):
            if od.min is not None and value < od.min:
                raise _abort(ABORT.TOO_LOW)
            if od.max is not None and value > od.max:
                raise _abort(ABORT.TOO_HIGH)
        if index == 0x1006 and self.locked_period_us is not None and value != self.locked_period_us:
            raise _abort(ABORT.RANGE)
        if index == 0x6060 and value not in (0, 10):
            raise _abort(ABORT.RANGE)  # this drive runs cyclic synchronous torque only
        if index == 0x1003 and subindex == 0 and value != 0:
            raise _abort(ABORT.RANGE)  # writing 0 clears the error history; nothing else
        if 0x1400 <= index < 0x1600 or 0x1800 <= index < 0x1A00:
            self._check_com(index, subindex, value)
        elif 0x1600 <= index < 0x1800 or 0x1A00 <= index < 0x1C00:
            self._check_mapping(index, subindex, value)
        self._pending.append((index, subindex, value))

    def _stored(self, index: int, subindex: int) -> int:
        return int(self._var(index, subindex).decode_raw(self.local.get_data(index, subindex)))

    def _check_com(self, index: int, subindex: int, value: int) -> None:
        if subindex != 1:
            return
        now = self._stored(index, 1)
        if not now & _COB_INVALID and not value & _COB_INVALID and (now & 0x7FF) != (value & 0x7FF):
            raise _abort(ABORT.DEVICE_STATE)  # a valid PDO's identifier cannot change

    def _check_mapping(self, index: int, subindex: int, value: int) -> None:
        com = index - 0x200
        if not self._stored(com, 1) & _COB_INVALID:
            raise _abort(ABORT.DEVICE_STATE)  # remapping an enabled PDO
        rpdo = index < 0x1800
        if subindex >= 1:
            if self._stored(index, 0) != 0:
                raise _abort(ABORT.DEVICE_STATE)
            if value:
                self._entry(value, rpdo)
            return
        entries = [self._stored(index, s) for s in range(1, value + 1)]
        bits = 0
        for i, entry in enumerate(entries):
            if not entry:
                raise _abort(ABORT.CANNOT_MAP)
            self._entry(entry, rpdo)
            if (entry >> 16, (entry >> 8) & 0xFF) == CRC_OBJECT and (i != len(entries) - 1 or bits % 8):
                raise _abort(ABORT.INCOMPATIBLE)  # the CRC covers everything before it: last, a whole byte
            bits += entry & 0xFF
        if bits > 64:
            raise _abort(ABORT.PDO_LENGTH)

    def _entry(self, entry: int, rpdo: bool) -> None:
        obj_index, obj_sub, bits = entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
        if obj_index not in self.od:
            raise _abort(ABORT.NO_OBJECT)
        obj = self.od[obj_index]
        if hasattr(obj, "subindices"):
            if obj_sub not in obj.subindices:
                raise _abort(ABORT.NO_SUBINDEX)
            obj = obj[obj_sub]
        if not obj.pdo_mappable or len(obj) != bits or (rpdo and not obj.writable) or (not rpdo and not obj.readable):
            raise _abort(ABORT.CANNOT_MAP)
