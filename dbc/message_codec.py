"""What every per-message codec shares: the message's shape, its protection, its error messages.

A message codec encodes a tuple of physical values (in DBC signal order, ``crc`` excluded) into
the frame payload and decodes a payload back into such a tuple. Two implementations exist:
:class:`canrig.dbc.cantools_codec.CantoolsMessageCodec` (the reference: cantools does the work) and
:class:`canrig.dbc.compiled.CompiledMessageCodec` (generated once from the same cantools definition, for
the hot path). Both derive from :class:`MessageCodec`, so they agree on the shape of a message and
word their errors identically.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import cantools

from canrig.dbc.errors import ContractError, FrameError

__all__ = ["MessageCodec", "Value"]

#: A physical signal value: ``int`` for unscaled integer signals, ``float`` for scaled ones.
Value = int | float


class MessageCodec(ABC):
    """Encoder/decoder of one DBC message (abstract).

    A message is *protected* when its last signal is called ``crc`` and fills the last byte: then
    :meth:`encode` seals the CRC-8 (:func:`canrig.dbc.e2e.crc8`) and :meth:`decode` checks it.

    :param message: the cantools message definition.
    :raises ValueError: if a ``crc`` signal exists but is not the last signal or does not fill
        the last byte.
    :raises ContractError: for a multiplexed or container message (a fixed tuple of values
        cannot describe one).
    """

    #: Which implementation this is (``"cantools"``, ``"struct"``, ``"bits"``).
    backend: str = ""

    def __init__(self, message: cantools.database.can.Message) -> None:
        if message.is_multiplexed() or message.is_container:
            raise ContractError(f"{message.name}: multiplexed and container messages are not supported")
        self.message = message
        self.name: str = message.name
        self.frame_id: int = message.frame_id
        self.length: int = message.length
        names = [s.name for s in message.signals]
        self.protected: bool = bool(names) and names[-1] == "crc"
        if "crc" in names and not self.protected:
            raise ValueError(f"{self.name}: the crc signal must be the last signal")
        if self.protected:
            crc_sig = message.get_signal_by_name("crc")
            if crc_sig.start != 8 * (self.length - 1) or crc_sig.length != 8 or crc_sig.byte_order != "little_endian":
                raise ValueError(f"{self.name}: the crc signal must fill the last byte")
        #: Signal names in tuple order (``crc`` excluded).
        self.signals: tuple[str, ...] = tuple(n for n in names if n != "crc")
        #: DBC range ``(minimum, maximum)`` per signal in tuple order (``None``: unbounded).
        self.ranges: tuple[tuple[Value | None, Value | None], ...] = tuple(
            (s.minimum, s.maximum) for s in message.signals if s.name != "crc"
        )

    # -- the interface ----------------------------------------------------------------------
    @abstractmethod
    def encode(self, values: Sequence[Value]) -> bytes:
        """Encode physical *values* (in :attr:`signals` order) into the frame payload.

        Values are converted as cantools does: ``round((value - offset) / scale)`` for integer
        signals (Python's :func:`round`, half to even), the CRC byte is sealed last.

        :raises ValueError: if the number of values is wrong or a value is outside the signal's
            DBC range (``MSG.signal = value is outside [lo, hi]``).
        """

    @abstractmethod
    def decode(self, data: bytes | bytearray) -> tuple[Value, ...]:
        """Decode a payload into physical values (in :attr:`signals` order), ``raw * scale + offset``.

        :raises FrameError: ``dlc`` if the length differs from the DBC, ``crc`` if the CRC fails.
        """

    # -- signals by name ---------------------------------------------------------------------
    def index(self, signal: str) -> int:
        """Position of *signal* in the value tuple (resolve once; indexing costs nothing per frame).

        :raises ContractError: if the message has no such signal.
        """
        try:
            return self.signals.index(signal)
        except ValueError:
            raise ContractError(f"{self.name} has no signal {signal!r} (signals: {', '.join(self.signals)})") from None

    def require_positions(self, **positions: int) -> None:
        """Check that each named signal sits at the given position of the value tuple.

        Code that reads ``values[STATUS_STATUSWORD]`` or builds ``(torque_nm, counter)`` names its
        positions once, as constants, and calls this when it looks the codec up: reading by index is
        then reading by name, at no cost per frame, and a DBC whose layout moved is refused.

        :raises ContractError: naming the message, the signal, where the code expects it and where
            the DBC has it.
        """
        for signal, at in positions.items():
            where = self.index(signal)
            if where != at:
                raise ContractError(
                    f"{self.name}.{signal} is signal {where} of the DBC message, the code reads it as signal {at} "
                    f"(signals: {', '.join(self.signals)})"
                )

    def require_signals(self, *signals: str) -> None:
        """Check that the value tuple is exactly *signals*, in this order (for frame builders).

        :raises ContractError: if the DBC message's signals differ.
        """
        if self.signals != signals:
            raise ContractError(
                f"{self.name}: the DBC message has signals ({', '.join(self.signals)}), "
                f"the code builds ({', '.join(signals)})"
            )

    # -- errors both implementations raise, worded once -------------------------------------
    def count_error(self, values: Sequence[Value]) -> ValueError:
        """The error for a wrong number of values."""
        return ValueError(f"{self.name}: expected {len(self.signals)} values {self.signals}, got {len(values)}")

    def range_error(self, index: int, value: Value) -> ValueError:
        """The error for signal number *index* set to *value* outside its DBC range."""
        lo, hi = self.ranges[index]
        return ValueError(f"{self.name}.{self.signals[index]} = {value!r} is outside [{lo}, {hi}]")

    def check_ranges(self, values: Sequence[Value]) -> None:
        """Raise :meth:`range_error` for the first value outside its DBC range.

        :raises ValueError: as :meth:`range_error`.
        """
        for i, ((lo, hi), value) in enumerate(zip(self.ranges, values)):
            if (lo is not None and value < lo) or (hi is not None and value > hi):
                raise self.range_error(i, value)

    def dlc_error(self, data: bytes | bytearray) -> FrameError:
        """The rejection of a payload of the wrong length."""
        return FrameError("dlc", f"{self.name} needs {self.length} bytes, got {len(data)}")

    def crc_error(self) -> FrameError:
        """The rejection of a payload whose CRC byte does not match."""
        return FrameError("crc", f"{self.name}: CRC mismatch")

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name} 0x{self.frame_id:03X} [{self.length}] {self.backend}>"
