"""The bus contract between ``firmware_py`` and ``rig_sim``.

The DBC file next to this module (:data:`DBC_PATH`) defines every frame on the bus. This package is
the *one* place that loads it; both sides import it, and neither imports the other, exactly as real
firmware and a real drive only share their CAN database.

Besides the loader it holds what the contract implies for both ends: the codec
(:mod:`dbc.codec`), end-to-end protection (:mod:`dbc.e2e`), the CiA 301/402 constants
(:mod:`dbc.canopen`) and the shared configuration-file helpers (:mod:`dbc.configfile`).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import cantools

from dbc.errors import ContractError, FrameError

__all__ = [
    "DBC_PATH",
    "ContractError",
    "FrameError",
    "load_database",
    "message",
    "choices",
]

#: Path of the canonical DBC file.
DBC_PATH: Path = Path(__file__).resolve().parent / "canrig.dbc"


@lru_cache(maxsize=None)
def load_database(path: str | None = None) -> cantools.database.can.Database:
    """Load the bus contract through cantools (cached per path).

    :param path: a DBC file; default :data:`DBC_PATH`.
    :returns: the cantools database (strict: overlapping signals are an error).
    :raises ContractError: if the file is missing or does not parse.
    """
    file = Path(path) if path is not None else DBC_PATH
    try:
        db = cantools.database.load_file(str(file), database_format="dbc", strict=True)
    except FileNotFoundError as exc:
        raise ContractError(f"{file}: DBC file not found") from exc
    except Exception as exc:  # cantools raises several parse error types
        raise ContractError(f"{file}: cannot load DBC: {exc}") from exc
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
