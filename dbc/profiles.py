"""Bus profiles: which DBC describes the PDOs, and the PDO mapping that DBC implies.

``canrig``
    :data:`canrig.dbc.DBC_PATH`: canrig's frames, with the SYNC counter (object 0x2F01) and the
    CRC-8 (0x2F02) mapped as manufacturer objects; torques in 0.01 Nm, which is 1 per mille of a
    10 Nm rated torque (0x6076 = 10 000 mNm).
``cia402``
    ``canrig-cia402.dbc``: what a stock CiA 402 drive speaks in cyclic synchronous torque mode:
    0x6071/0x6077 in per mille of the rated torque 0x6076, 0x6064 in counts, no counter, no CRC.

The DBC stays the single source of truth for the frame layouts: every PDO signal names its object
in the signal attribute ``CANopenObject`` (``"0x6064:00"``), a PDO's number follows from its
identifier (TPDO k on 0x180 + 0x100 (k - 1) + node, RPDO k on 0x200 + 0x100 (k - 1) + node) and its
transmission type from ``CanrigEverySyncs`` (N > 0: synchronous, every N-th SYNC; 0: 255, event
driven). :func:`pdo_plan` turns that into the mapping records the controller writes.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from canrig.dbc import DBC_PATH, load_database
from canrig.dbc.errors import ContractError

__all__ = [
    "OBJECT_ATTRIBUTE",
    "PDO_COUNT",
    "PROFILES",
    "PdoConfig",
    "pdo_plan",
    "profile_codec",
    "profile_database",
    "profile_path",
    "signal_object",
]

#: Profile names, the values of ``[run] profile`` and ``canrig run --profile``.
PROFILES = ("canrig", "cia402")
#: The signal attribute naming the object a PDO signal maps.
OBJECT_ATTRIBUTE = "CANopenObject"
#: RPDOs and TPDOs the drive's EDS has (``NrOfRXPDO``/``NrOfTXPDO``).
PDO_COUNT = 4
#: Bit 31 of a PDO COB-ID: the PDO is not valid (disabled).
COB_INVALID = 0x80000000

_PATHS = {"canrig": DBC_PATH, "cia402": DBC_PATH.with_name("canrig-cia402.dbc")}


def profile_path(profile: str) -> Path:
    """The DBC of *profile*.

    :raises ValueError: for an unknown profile.
    """
    try:
        return _PATHS[profile]
    except KeyError:
        raise ValueError(f"profile {profile!r}: must be one of {', '.join(PROFILES)}") from None


def profile_database(profile: str) -> Any:
    """The cantools database of *profile* (the canonical one for ``canrig``)."""
    if profile == "canrig":
        return load_database()
    db = load_database(str(profile_path(profile)))
    from canrig.dbc.canopen import check_vocabulary

    check_vocabulary(db, profile_path(profile))
    return db


@functools.cache
def _codec(profile: str, backend: str) -> Any:
    from canrig.dbc.codec import Codec

    return Codec(profile_database(profile), backend)


def profile_codec(profile: str = "canrig", backend: str | None = None) -> Any:
    """The :class:`~canrig.dbc.codec.Codec` of *profile* (``canrig``: :func:`canrig.dbc.codec.get_codec`)."""
    from canrig.dbc.codec import get_codec

    if profile == "canrig":
        return get_codec(backend)
    profile_path(profile)
    return _codec(profile, backend or "compiled")


def signal_object(signal: Any) -> tuple[int, int] | None:
    """``(index, subindex)`` a DBC signal maps (attribute ``CANopenObject``), or ``None``."""
    attrs = getattr(getattr(signal, "dbc", None), "attributes", None) or {}
    attr = attrs.get(OBJECT_ATTRIBUTE)
    text = getattr(attr, "value", "") if attr is not None else ""
    if not text:
        return None
    index, _, sub = str(text).partition(":")
    return int(index, 16), int(sub or "0", 16)


@dataclass(frozen=True)
class PdoConfig:
    """One PDO as the controller configures it.

    :ivar kind: ``rpdo`` (the controller sends, the drive receives) or ``tpdo``.
    :ivar number: 1..:data:`PDO_COUNT`.
    :ivar cob_id: the 11-bit identifier.
    :ivar enabled: whether the PDO is valid (COB-ID bit 31 clear).
    :ivar trans_type: CiA 301 transmission type (1..240 synchronous, 255 event driven).
    :ivar entries: ``(index, subindex, bits)`` in frame order.
    :ivar message: the DBC message (``None`` for a PDO this plant does not use).
    """

    kind: str
    number: int
    cob_id: int
    enabled: bool
    trans_type: int
    entries: tuple[tuple[int, int, int], ...]
    message: str | None = None

    @property
    def com_index(self) -> int:
        """Index of the communication record (0x1400 + n - 1 or 0x1800 + n - 1)."""
        return (0x1400 if self.kind == "rpdo" else 0x1800) + self.number - 1

    @property
    def map_index(self) -> int:
        """Index of the mapping record (0x1600 + n - 1 or 0x1A00 + n - 1)."""
        return self.com_index + 0x200

    @property
    def cob_value(self) -> int:
        """The value of sub 1 of the communication record (bit 31 set when disabled)."""
        return self.cob_id | (0 if self.enabled else COB_INVALID)

    @property
    def map_values(self) -> tuple[int, ...]:
        """Mapping entries as written to subs 1..n: index << 16 | subindex << 8 | bits."""
        return tuple(i << 16 | s << 8 | b for i, s, b in self.entries)


def _base(kind: str, number: int) -> int:
    return (0x180 if kind == "tpdo" else 0x200) + 0x100 * (number - 1)


def _identify(frame_id: int, node_id: int) -> tuple[str, int] | None:
    for kind in ("tpdo", "rpdo"):
        for number in range(1, PDO_COUNT + 1):
            if frame_id == _base(kind, number) + node_id:
                return kind, number
    return None


def _entries(message: Any, file: str) -> tuple[tuple[int, int, int], ...]:
    """Mapping entries of a DBC message, in bit order; the signals must tile the frame."""
    out = []
    at = 0
    for sig in sorted(message.signals, key=lambda s: s.start):
        obj = signal_object(sig)
        if obj is None:
            raise ContractError(f"{file}: {message.name}.{sig.name} has no {OBJECT_ATTRIBUTE} attribute")
        if sig.byte_order != "little_endian" or sig.start != at:
            raise ContractError(
                f"{file}: {message.name}.{sig.name} starts at bit {sig.start}, the PDO mapping needs "
                f"little-endian signals back to back from bit 0 (next free bit {at})"
            )
        out.append((obj[0], obj[1], sig.length))
        at += sig.length
    if at != 8 * message.length:
        raise ContractError(f"{file}: {message.name} maps {at} bits in a {message.length}-byte frame")
    return tuple(out)


def pdo_plan(profile: str, node_id: int, plant: str) -> tuple[PdoConfig, ...]:
    """Every RPDO and TPDO of drive *node_id* as the DBC of *profile* defines them for *plant*.

    PDOs whose message is on *plant*'s bus are enabled with the DBC's mapping; every other PDO
    of the EDS is written disabled, with its default identifier and an empty mapping.

    :raises ContractError: if a PDO message's signals do not name their objects or leave gaps.
    """
    from canrig.dbc.schedule import EVERY_ATTRIBUTE, PLANTS_ATTRIBUTE

    db = profile_database(profile)
    file = profile_path(profile).name
    found: dict[tuple[str, int], PdoConfig] = {}
    for msg in db.messages:
        ident = _identify(msg.frame_id, node_id)
        if ident is None:
            continue
        attrs = msg.dbc.attributes if msg.dbc is not None else {}
        plants = str(attrs[PLANTS_ATTRIBUTE].value).split(",") if PLANTS_ATTRIBUTE in attrs else []
        if plant not in plants:
            continue
        every = int(attrs[EVERY_ATTRIBUTE].value) if EVERY_ATTRIBUTE in attrs else 0
        kind, number = ident
        found[ident] = PdoConfig(
            kind, number, msg.frame_id, True, every if every > 0 else 255, _entries(msg, file), msg.name
        )
    plan = []
    for kind in ("rpdo", "tpdo"):
        for number in range(1, PDO_COUNT + 1):
            plan.append(
                found.get((kind, number)) or PdoConfig(kind, number, _base(kind, number) + node_id, False, 255, ())
            )
    return tuple(plan)
