"""Frame codec built from the DBC.

A :class:`MessageCodec` encodes and decodes one message with its signals as a tuple in DBC order.
For protected messages (those with a ``crc`` signal in the last byte) the CRC is not part of the
tuple: :meth:`MessageCodec.encode` seals the frame and :meth:`MessageCodec.decode` checks it.

The codec is a thin layer over cantools; both ends use it for every frame they send or receive.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import cantools

from dbc import load_database
from dbc.e2e import crc8
from dbc.errors import FrameError

__all__ = ["MessageCodec", "Codec", "get_codec"]

Value = int | float


class MessageCodec:
    """Encoder/decoder of one DBC message.

    :param message: the cantools message definition.
    """

    def __init__(self, message: cantools.database.can.Message) -> None:
        self._msg = message
        self.name: str = message.name
        self.frame_id: int = message.frame_id
        self.length: int = message.length
        names = [s.name for s in message.signals]
        self.protected: bool = bool(names) and names[-1] == "crc"
        if "crc" in names and not self.protected:
            raise ValueError(f"{self.name}: the crc signal must be the last signal")
        if self.protected:
            crc_sig = message.get_signal_by_name("crc")
            if crc_sig.start != 8 * (self.length - 1) or crc_sig.length != 8:
                raise ValueError(f"{self.name}: the crc signal must fill the last byte")
        #: Signal names in tuple order (``crc`` excluded).
        self.signals: tuple[str, ...] = tuple(n for n in names if n != "crc")
        self._ranges = {
            s.name: (s.minimum, s.maximum) for s in message.signals if s.name != "crc"
        }

    def encode(self, values: Sequence[Value]) -> bytes:
        """Encode physical *values* (in :attr:`signals` order) into the frame payload.

        :raises ValueError: if the number of values is wrong or a value is outside the signal's
            DBC range (the message names signal, value and range).
        """
        if len(values) != len(self.signals):
            raise ValueError(
                f"{self.name}: expected {len(self.signals)} values {self.signals}, got {len(values)}"
            )
        data = dict(zip(self.signals, values))
        for name, value in data.items():
            lo, hi = self._ranges[name]
            if (lo is not None and value < lo) or (hi is not None and value > hi):
                raise ValueError(f"{self.name}.{name} = {value!r} is outside [{lo}, {hi}]")
        if self.protected:
            data["crc"] = 0
        try:
            payload = bytearray(self._msg.encode(data, scaling=True, strict=True))
        except (cantools.database.EncodeError, ValueError, TypeError) as exc:
            raise ValueError(f"{self.name}: cannot encode {data}: {exc}") from exc
        if self.protected:
            payload[-1] = crc8(self.frame_id, payload[:-1])
        return bytes(payload)

    def decode(self, data: bytes | bytearray) -> tuple[Value, ...]:
        """Decode a payload into physical values (in :attr:`signals` order).

        :raises FrameError: ``dlc`` if the length differs from the DBC, ``crc`` if the CRC fails.
        """
        if len(data) != self.length:
            raise FrameError("dlc", f"{self.name} needs {self.length} bytes, got {len(data)}")
        if self.protected and data[-1] != crc8(self.frame_id, data[:-1]):
            raise FrameError("crc", f"{self.name}: CRC mismatch")
        decoded = self._msg.decode(bytes(data), decode_choices=False, scaling=True)
        return tuple(decoded[name] for name in self.signals)


class Codec:
    """Every message of the contract, by name and by frame id."""

    def __init__(self, database: cantools.database.can.Database) -> None:
        self.by_name: dict[str, MessageCodec] = {}
        self.by_id: dict[int, MessageCodec] = {}
        for msg in database.messages:
            mc = MessageCodec(msg)
            self.by_name[mc.name] = mc
            self.by_id[mc.frame_id] = mc

    def __getitem__(self, name: str) -> MessageCodec:
        return self.by_name[name]


@lru_cache(maxsize=None)
def get_codec() -> Codec:
    """The codec of the canonical DBC (built once)."""
    return Codec(load_database())
