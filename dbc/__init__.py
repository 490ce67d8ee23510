"""The bus contract between ``firmware_py`` and ``rig_sim``.

The DBC file next to this module (:data:`DBC_PATH`) defines every frame on the bus. This package is
the *one* place that loads it; both sides import it, and neither imports the other, exactly as real
firmware and a real drive only share their CAN database.

Besides the loader it holds what the contract implies for both ends: the codec
(:mod:`canrig.dbc.codec`), end-to-end protection (:mod:`canrig.dbc.e2e`), the CiA 301/402 constants
(:mod:`canrig.dbc.canopen`) and the shared configuration-file helpers (:mod:`canrig.runtime.configfile`).
"""

from __future__ import annotations

import re
from functools import cache
from pathlib import Path

import cantools

from canrig.dbc.errors import ContractError, FrameError

__all__ = [
    "DBC_PATH",
    "ContractError",
    "FrameError",
    "choices",
    "load_database",
    "message",
]

#: Path of the canonical DBC file.
DBC_PATH: Path = Path(__file__).resolve().parent / "canrig.dbc"


@cache
def load_database(path: str | None = None) -> cantools.database.can.Database:
    """Load the bus contract through cantools (cached per path).

    Nothing reads the DBC at import time: the first caller loads it, so a broken file is a
    :class:`ContractError` (one line, ``FILE:LINE: what``, exit status 2 from the command line),
    never a traceback at start-up. The canonical DBC is also checked against the CiA 301/402
    vocabulary (:func:`canrig.dbc.canopen.check_vocabulary`).

    :param path: a DBC file; default :data:`DBC_PATH`.
    :returns: the cantools database (strict: overlapping signals are an error).
    :raises ContractError: if the file is missing, does not parse, or (the canonical DBC) its value
        tables disagree with the standards.
    """
    file = Path(path) if path is not None else DBC_PATH
    try:
        db = cantools.database.load_file(str(file), database_format="dbc", strict=True)
    except FileNotFoundError as exc:
        raise ContractError(f"{file}: DBC file not found") from exc
    except Exception as exc:
        text = " ".join(str(exc).split())
        where = re.search(r"at line (\d+)", text)
        prefix = f"{file}:{where.group(1)}" if where else str(file)
        raise ContractError(f"{prefix}: cannot load DBC: {text}") from exc
    if path is None:
        from canrig.dbc.canopen import check_vocabulary  # canopen's enums need no DBC; no cycle at import

        check_vocabulary(db, file)
    if not isinstance(db, cantools.database.can.Database):
        raise ContractError(f"{file}: not a CAN database")
    return db


def message(name: str) -> cantools.database.can.Message:
    """Return the message called *name* from the contract.

    :raises ContractError: if the DBC has no such message.
    """
    try:
        return load_database().get_message_by_name(name)
    except KeyError as exc:
        raise ContractError(f"{DBC_PATH.name}: no message named {name!r}") from exc


def choices(message_name: str, signal_name: str) -> dict[str, int]:
    """Value table of a signal, as ``{name: value}`` (the DBC's ``VAL_`` entry).

    :raises ContractError: if the message, the signal or its value table is missing.
    """
    msg = message(message_name)
    try:
        sig = msg.get_signal_by_name(signal_name)
    except KeyError as exc:
        raise ContractError(f"{DBC_PATH.name}: {message_name} has no signal {signal_name!r}") from exc
    if not sig.choices:
        raise ContractError(f"{DBC_PATH.name}: {message_name}.{signal_name} has no value table")
    return {str(text): int(value) for value, text in sig.choices.items()}
