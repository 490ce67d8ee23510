"""The reference codec: cantools encodes and decodes, this layer adds ranges, DLC and CRC.

It is what the compiled codec (:mod:`canrig.dbc.compiled`) is proven identical to, and what
``get_codec("cantools")`` returns. It is too slow for the hot path (tens of microseconds per
frame), never wrong by construction: every bit comes from cantools.
"""

from __future__ import annotations

from collections.abc import Sequence

import cantools

from canrig.dbc.e2e import crc8
from canrig.dbc.message_codec import MessageCodec, Value

__all__ = ["CantoolsMessageCodec"]


class CantoolsMessageCodec(MessageCodec):
    """One message encoded and decoded by cantools (``scaling=True``, ``strict=True``).

    :param message: the cantools message definition.
    """

    backend = "cantools"

    def encode(self, values: Sequence[Value]) -> bytes:
        """See :meth:`MessageCodec.encode`.

        :raises ValueError: wrong count, out of range, or anything cantools refuses.
        """
        if len(values) != len(self.signals):
            raise self.count_error(values)
        self.check_ranges(values)
        data = dict(zip(self.signals, values))
        if self.protected:
            data["crc"] = 0
        try:
            payload = bytearray(self.message.encode(data, scaling=True, strict=True))
        except (cantools.database.EncodeError, ValueError, TypeError, OverflowError) as exc:
            raise ValueError(f"{self.name}: cannot encode {data}: {exc}") from exc
        if self.protected:
            payload[-1] = crc8(self.frame_id, bytes(payload[:-1]))
        return bytes(payload)

    def decode(self, data: bytes | bytearray) -> tuple[Value, ...]:
        """See :meth:`MessageCodec.decode`.

        :raises FrameError: ``dlc`` or ``crc``.
        """
        if len(data) != self.length:
            raise self.dlc_error(data)
        if self.protected and data[-1] != crc8(self.frame_id, bytes(data[:-1])):
            raise self.crc_error()
        decoded = self.message.decode(bytes(data), decode_choices=False, scaling=True)
        assert isinstance(decoded, dict)  # a plain message (no container)
        return tuple(decoded[name] for name in self.signals)  # type: ignore[misc]  # numbers: decode_choices=False
