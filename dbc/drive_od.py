"""The drive's object dictionary: ``canrig-drive.eds`` (CiA 306), read with the ``canopen`` library.

Both ends need it: the rig serves it (:mod:`canrig.rig_sim.od`), the controller's bring-up and
``canrig drive`` encode and name objects with it. Like the DBC, it is read on first use, never at
import time. This module also words what both ends say about an object: its name
(``0x1006:00 Communication cycle period``), an SDO abort code's meaning, and the one line that
refuses a start (:func:`refusal`).
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from canrig.dbc.errors import ContractError

__all__ = [
    "ABORT",
    "EDS_PATH",
    "ObjectRef",
    "abort_text",
    "describe",
    "load_od",
    "parse_object",
    "refusal",
    "variable",
]

#: Path of the drive's EDS.
EDS_PATH: Path = Path(__file__).resolve().parent / "canrig-drive.eds"


class ABORT:
    """CiA 301 SDO abort codes the drive sends (the canopen library names them all)."""

    TIMEOUT = 0x05040000
    WRITE_ONLY = 0x06010001
    READ_ONLY = 0x06010002
    NO_OBJECT = 0x06020000
    CANNOT_MAP = 0x06040041
    PDO_LENGTH = 0x06040042
    INCOMPATIBLE = 0x06040043
    LENGTH = 0x06070010
    NO_SUBINDEX = 0x06090011
    RANGE = 0x06090030
    TOO_HIGH = 0x06090031
    TOO_LOW = 0x06090032
    GENERAL = 0x08000000
    CANNOT_STORE = 0x08000020
    DEVICE_STATE = 0x08000022


@functools.cache
def load_od(node_id: int = 1, path: str | None = None) -> Any:
    """The object dictionary of drive *node_id* (``$NODEID`` resolved), cached per node and file.

    :returns: a :class:`canopen.objectdictionary.ObjectDictionary` (treat it as read-only).
    :raises ContractError: if the EDS is missing or does not parse.
    """
    import logging

    import canopen  # imported late: `canrig --help` and the DBC-only paths stay fast

    # canopen warns when it encodes a value outside the EDS limits; the drive is the judge (it
    # answers with an abort code, which is what canrig reports), so the warning would only be noise
    logging.getLogger("canopen.objectdictionary").setLevel(logging.ERROR)

    file = Path(path) if path is not None else EDS_PATH
    if not file.exists():
        raise ContractError(f"{file}: EDS file not found")
    try:
        return canopen.import_od(str(file), node_id)
    except Exception as exc:  # canopen raises what configparser and its own reader raise
        raise ContractError(f"{file}: cannot load EDS: {' '.join(str(exc).split())}") from exc


def variable(index: int, subindex: int = 0, node_id: int = 1) -> Any:
    """The :class:`canopen.objectdictionary.ODVariable` of ``index:subindex``, or ``None``."""
    od = load_od(node_id)
    if index not in od:
        return None
    obj = od[index]
    if hasattr(obj, "subindices"):
        return obj.subindices.get(subindex) if subindex in obj.subindices else None
    return obj if subindex == 0 else None


def describe(index: int, subindex: int = 0) -> str:
    """``0x1006:00 Communication cycle period`` (``(not in the EDS)`` for an unknown object)."""
    var = variable(index, subindex)
    if var is None:
        return f"0x{index:04X}:{subindex:02X} (not in the EDS)"
    parent = getattr(var, "parent", None)
    name = f"{getattr(parent, 'name', '')}, {var.name}" if hasattr(parent, "subindices") else var.name
    return f"0x{index:04X}:{subindex:02X} {name}"


def abort_text(code: int) -> str:
    """``SDO abort 0x06090032 (Value of parameter written too low)``."""
    from canopen.sdo.exceptions import SdoAbortedError

    meaning = SdoAbortedError.CODES.get(code)
    return f"SDO abort 0x{code:08X}" + (f" ({meaning})" if meaning else "")


def refusal(node: int, index: int, subindex: int, value: object, why: str) -> str:
    """The one line that refuses a start: node, object (index:sub and name), value, reason."""
    shown = f"0x{value:X}" if isinstance(value, int) and not isinstance(value, bool) and value >= 0x10000 else value
    return f"node {node}: {describe(index, subindex)} = {shown}: {why}"


@dataclass(frozen=True)
class ObjectRef:
    """``index:subindex`` as parsed from ``0x6064``, ``6064:0``, ``0x1018:01``."""

    index: int
    subindex: int = 0

    def __str__(self) -> str:
        return f"0x{self.index:04X}:{self.subindex:02X}"


_OBJECT = re.compile(r"^(?:0x)?([0-9a-fA-F]{1,4})(?::(?:0x)?([0-9a-fA-F]{1,2}))?$")


def parse_object(text: str) -> ObjectRef:
    """Parse ``INDEX[:SUB]`` (hexadecimal, ``0x`` optional).

    :raises ValueError: naming the text and the expected form.
    """
    m = _OBJECT.match(text.strip())
    if not m:
        raise ValueError(f"{text!r}: expected INDEX[:SUB] in hexadecimal, e.g. 0x6064 or 0x1018:01")
    return ObjectRef(int(m.group(1), 16), int(m.group(2), 16) if m.group(2) else 0)
