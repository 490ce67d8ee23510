"""Exceptions shared by both ends of the bus."""

from __future__ import annotations

from canrig.runtime.errors import CanrigError


class ContractError(CanrigError, RuntimeError):
    """The DBC file is missing, malformed, or lacks something the code relies on."""

    exit_code = 2


class FrameError(CanrigError, ValueError):
    """A received frame violates the contract and was rejected.

    :param reason: short machine-readable tag used for rejection counters, one of
        ``unknown_id``, ``dlc``, ``crc``, ``stale``, ``duplicate``, ``range``, ``implausible``, ``remote``,
        ``error_frame``, ``extended_id``, ``fd``.
    :param detail: human-readable explanation.
    """

    def __init__(self, reason: str, detail: str = "") -> None:
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason
        self.detail = detail
