"""Received PDOs the drive drops, never silently: counted in 0x2F30, announced by EMCY once per burst.

CiA 301 has the drive answer a PDO of the wrong length with EMCY 0x8210 ("PDO not processed due to
length error"). canrig's profile adds two manufacturer-specific checks of an RPDO that maps them:
its CRC-8 (object 0x2F02, EMCY 0xFF01) and its SYNC counter (0x2F01, EMCY 0xFF02: the command
answers no SYNC of now, e.g. it arrived after the next SYNC went out). Every dropped PDO is counted
(object 0x2F30, sub 1 length, sub 2 CRC, sub 3 counter, readable over SDO); the EMCY goes out once
per burst: at the first failure of its kind after a PDO of that drive that passed the check, so a
corrupted link does not flood the bus. The error history 0x1003 records each EMCY sent.
"""

from __future__ import annotations

from canrig.dbc.canopen import EmcyCode

__all__ = ["KINDS", "PdoErrors"]

#: Check -> (0x2F30 subindex, EMCY error code).
KINDS: dict[str, tuple[int, EmcyCode]] = {
    "dlc": (1, EmcyCode.pdo_length_error),
    "crc": (2, EmcyCode.pdo_crc_error),
    "counter": (3, EmcyCode.pdo_counter_error),
}


class PdoErrors:
    """Dropped-PDO counts and the burst state of the drives *nodes*."""

    def __init__(self, nodes: tuple[int, ...] | list[int]) -> None:
        #: Per node: dropped PDOs by check (``dlc``, ``crc``, ``counter``).
        self.counts: dict[int, dict[str, int]] = {n: dict.fromkeys(KINDS, 0) for n in nodes}
        self._in_burst: dict[int, set[str]] = {n: set() for n in nodes}

    def dropped(self, node: int, kind: str) -> EmcyCode | None:
        """A PDO of *node* failed check *kind*: count it.

        :returns: the EMCY code to send, or ``None`` inside a burst already announced.
        """
        self.counts[node][kind] += 1
        burst = self._in_burst[node]
        if kind in burst:
            return None
        burst.add(kind)
        return KINDS[kind][1]

    def passed(self, node: int, *kinds: str) -> None:
        """A PDO of *node* passed the checks *kinds* (none named: every check): their bursts are over."""
        burst = self._in_burst[node]
        if burst:  # empty but after a drop (every PDO received asks this)
            if kinds:
                burst.difference_update(kinds)
            else:
                burst.clear()

    def value(self, node: int, subindex: int) -> int:
        """Object 0x2F30:*subindex* of *node*."""
        for kind, (sub, _code) in KINDS.items():
            if sub == subindex:
                return self.counts[node][kind] & 0xFFFFFFFF
        return 3 if subindex == 0 else 0
