"""What the DBC says about a frame, for replay: who sends it, its name, its bytes and signals.

Which frames are the controller's is read from the DBC (messages whose sender is ``CONTROLLER``),
not from a trace's ``T``/``R`` marks, so traces recorded by other tools (``candump -l``,
python-can's ``can.logger``) replay the same way as canrig's own.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import can

from canrig.dbc import load_database
from canrig.dbc.e2e import crc8
from canrig.dbc.profiles import profile_database

__all__ = [
    "CONTROLLER_NODE",
    "controller_ids",
    "decode_signals",
    "frame_text",
    "in_dbc",
    "is_controller_frame",
    "message_name",
    "same_frame",
    "signals_text",
    "sync_id",
]

#: The DBC node name of the controller.
CONTROLLER_NODE = "CONTROLLER"


@cache
def controller_ids() -> frozenset[int]:
    """Ids of every DBC message the controller sends (NMT, SYNC, commands, controlwords, heartbeat)."""
    return frozenset(m.frame_id for m in load_database().messages if CONTROLLER_NODE in m.senders)


@cache
def sync_id() -> int:
    """Id of the SYNC message: the ticks of a trace are counted by it."""
    return load_database().get_message_by_name("SYNC").frame_id


def is_controller_frame(msg: can.Message) -> bool:
    """A standard data frame with an id the controller sends (DBC sender ``CONTROLLER``)."""
    return (
        not msg.is_error_frame
        and not msg.is_extended_id
        and not msg.is_remote_frame
        and msg.arbitration_id in controller_ids()
    )


def in_dbc(msg: can.Message) -> bool:
    """The frame's id is a message of the DBC."""
    if msg.is_error_frame or msg.is_extended_id:
        return False
    try:
        load_database().get_message_by_frame_id(msg.arbitration_id)
    except KeyError:
        return False
    return True


def message_name(msg: can.Message) -> str:
    """DBC name of the frame, or a description of what it is instead."""
    if msg.is_error_frame:
        return "(error frame)"
    if not msg.is_extended_id:
        try:
            return load_database().get_message_by_frame_id(msg.arbitration_id).name
        except KeyError:
            pass
    width = 8 if msg.is_extended_id else 3
    return f"(id 0x{msg.arbitration_id:0{width}X}: not in the DBC)"


def frame_text(msg: can.Message) -> str:
    """candump notation: ``201#2C0017B4`` (``R`` for remote frames)."""
    if msg.is_error_frame:
        return "error-frame"
    ident = f"{msg.arbitration_id:08X}" if msg.is_extended_id else f"{msg.arbitration_id:03X}"
    if msg.is_remote_frame:
        return f"{ident}#R{msg.dlc or ''}"
    return f"{ident}#{'#0' if msg.is_fd else ''}{bytes(msg.data).hex().upper()}"


@cache
def _database(profile: str) -> Any:
    return profile_database(profile)


def decode_signals(msg: can.Message, profile: str = "canrig") -> dict[str, Any] | str:
    """The frame's signals by name (value tables applied, units appended) in the DBC of bus
    *profile*, or why they cannot be decoded. A ``crc`` signal is shown as ``ok`` or ``BAD``
    against the contract's CRC-8."""
    if msg.is_error_frame or msg.is_extended_id or msg.is_remote_frame:
        return "no signals"
    try:
        spec = _database(profile).get_message_by_frame_id(msg.arbitration_id)
    except KeyError:
        return "not in the DBC"
    data = bytes(msg.data)
    if len(data) != spec.length:
        return f"cannot decode: {spec.name} needs {spec.length} bytes, the frame has {len(data)}"
    try:
        values = spec.decode(data, decode_choices=True, scaling=True)
    except Exception as exc:  # noqa: BLE001 - cantools raises several error types
        return f"cannot decode: {exc}"
    out: dict[str, Any] = {}
    for sig in spec.signals:
        value = values[sig.name]
        if sig.name == "crc":
            good = data[-1] == crc8(msg.arbitration_id, data[:-1])
            out["crc"] = f"0x{data[-1]:02X} {'ok' if good else 'BAD'}"
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            out[sig.name] = f"{value:g}{' ' + sig.unit if sig.unit else ''}"
        else:
            out[sig.name] = str(value)
    return out


def signals_text(msg: can.Message, profile: str = "canrig") -> str:
    """:func:`decode_signals` on one line."""
    sig = decode_signals(msg, profile)
    if isinstance(sig, str):
        return f"({sig})"
    return "  ".join(f"{k}={v}" for k, v in sig.items())


def same_frame(a: can.Message, b: can.Message) -> bool:
    """Byte for byte the same frame: id (and its format), kind, DLC and data."""
    return (
        a.arbitration_id == b.arbitration_id
        and a.is_extended_id == b.is_extended_id
        and a.is_remote_frame == b.is_remote_frame
        and a.is_error_frame == b.is_error_frame
        and a.is_fd == b.is_fd
        and a.dlc == b.dlc
        and bytes(a.data) == bytes(b.data)
    )
