"""CiA 301 / CiA 402 vocabulary of the contract.

The command and state *values* are the standards' (CiA 301 NMT and EMCY, CiA 402 controlword), so
they are written here as enums, and the DBC's value tables say the same for the tools that read
the DBC (cantools, a bus analyser). :func:`check_vocabulary` holds the two together: it runs when
the DBC is loaded (:func:`canrig.dbc.load_database`), and a value table that disagrees with the
standard's value is a :class:`~canrig.dbc.errors.ContractError` naming the file, the message and the
signal. Nothing here reads the DBC at import time, so a broken DBC is an error line, not a
traceback. What a value table cannot express (the statusword's bit meanings, CiA 402 state
decoding) is defined here too.
"""

from __future__ import annotations

import enum
from pathlib import Path
from typing import Any

from canrig.dbc.errors import ContractError

__all__ = [
    "CONTROLLER_NODE_ID",
    "DRIVE_NODE_IDS",
    "FEEDBACK_LAYOUTS",
    "NMT",
    "PDO_DROPPED",
    "Controlword",
    "EmcyCode",
    "NmtState",
    "PowerState",
    "StatusBits",
    "names_for_node",
    "power_state",
]

#: Heartbeat node id of the controller (HEARTBEAT_CONTROLLER = 0x700 + 0x7F).
CONTROLLER_NODE_ID = 0x7F
#: Drive node ids the DBC defines.
DRIVE_NODE_IDS = (1, 2)
#: The DBC bus layout (the plant names of its ``CanrigPlants`` attribute) a plant's feedback role
#: uses: a plant whose drives report ``ENCODERS_n`` (motor and load encoder) has the SEA's frames,
#: nodes and PDO mappings; one whose drives report ``JOINT_POSITION_n`` has the arm's.
FEEDBACK_LAYOUTS = {"encoders": "sea", "joint_position": "arm2"}


class NMT(enum.IntEnum):
    """NMT command specifiers (CiA 301), the DBC value table of ``NMT.command``."""

    start = 0x01
    stop = 0x02
    enter_pre_operational = 0x80
    reset_node = 0x81
    reset_communication = 0x82


class NmtState(enum.IntEnum):
    """NMT states reported in heartbeats (CiA 301), the value table of ``HEARTBEAT_n.nmt_state``."""

    boot_up = 0x00
    stopped = 0x04
    operational = 0x05
    pre_operational = 0x7F


class Controlword(enum.IntEnum):
    """CiA 402 controlword commands (low byte), the value table of ``CONTROLWORD_n.controlword``."""

    disable_voltage = 0x00
    quick_stop = 0x02
    shutdown = 0x06
    switch_on = 0x07
    enable_operation = 0x0F
    fault_reset = 0x80


class EmcyCode(enum.IntEnum):
    """Emergency error codes (CiA 301) the rig uses, the value table of ``EMCY_n.error_code`` and
    ``STATUS_n.error_code``."""

    no_error = 0x0000
    internal_software = 0x6100
    sync_timeout = 0x8100
    heartbeat_error = 0x8130
    pdo_length_error = 0x8210
    rpdo_timeout = 0x8250
    #: manufacturer-specific (0xFF00-0xFFFF): a received PDO failed canrig's CRC-8 (0x2F02)
    pdo_crc_error = 0xFF01
    #: manufacturer-specific: a received PDO's canrig SYNC counter (0x2F01) answers no SYNC of now
    pdo_counter_error = 0xFF02


#: EMCYs of a drive that dropped a received PDO and carries on (CiA 301 communication errors, not
#: drive faults): counted by the master, never a reason to stop.
PDO_DROPPED = frozenset({EmcyCode.pdo_length_error, EmcyCode.pdo_crc_error, EmcyCode.pdo_counter_error})


#: Which value tables of the DBC spell which enum: (message-name pattern, signal, enum); ``{n}`` is
#: every drive node, ``{h}`` every heartbeat producer.
VOCABULARY: tuple[tuple[str, str, type[enum.IntEnum]], ...] = (
    ("NMT", "command", NMT),
    ("HEARTBEAT_{h}", "nmt_state", NmtState),
    ("CONTROLWORD_{n}", "controlword", Controlword),
    ("EMCY_{n}", "error_code", EmcyCode),
    ("STATUS_{n}", "error_code", EmcyCode),
)


def check_vocabulary(db: Any, file: str | Path) -> None:
    """Check that the DBC's value tables spell the standard's values (:data:`VOCABULARY`).

    :param db: the cantools database loaded from *file*.
    :raises ContractError: naming the file, message, signal and the first value that disagrees.
    """
    name = Path(file).name
    heartbeats = [*(str(n) for n in DRIVE_NODE_IDS), "CONTROLLER"]
    for pattern, signal, vocab in VOCABULARY:
        names = {pattern.format(n=n, h=n) for n in DRIVE_NODE_IDS}
        if "{h}" in pattern:
            names = {pattern.format(h=h) for h in heartbeats}
        for message_name in sorted(names):
            try:
                sig = db.get_message_by_name(message_name).get_signal_by_name(signal)
            except KeyError:
                raise ContractError(f"{name}: {message_name} has no signal {signal!r}") from None
            table = {str(text): int(value) for value, text in (sig.choices or {}).items()}
            expected = {m.name: int(m) for m in vocab}
            if table != expected:
                wrong = sorted(set(table.items()) ^ set(expected.items()))
                raise ContractError(
                    f"{name}: value table of {message_name}.{signal} disagrees with {vocab.__name__} "
                    f"(CiA 301/402): {wrong[0][0]} = {wrong[0][1]}; expected {expected}"
                )


class StatusBits(enum.IntFlag):
    """CiA 402 statusword bits (object 0x6041)."""

    READY_TO_SWITCH_ON = 0x0001
    SWITCHED_ON = 0x0002
    OPERATION_ENABLED = 0x0004
    FAULT = 0x0008
    VOLTAGE_ENABLED = 0x0010
    QUICK_STOP = 0x0020
    SWITCH_ON_DISABLED = 0x0040
    WARNING = 0x0080
    REMOTE = 0x0200
    TARGET_REACHED = 0x0400
    INTERNAL_LIMIT_ACTIVE = 0x0800


class PowerState(enum.Enum):
    """CiA 402 power states, with the statusword a drive reports in each (bits 0-6, 9, 4).

    The masks (CiA 402 / IEC 61800-7-201, statusword bits 6, 5, 3, 2, 1, 0): not ready to switch on
    ``x0xx 0000``, switch on disabled ``x1xx 0000``, ready to switch on ``x01x 0001``, switched on
    ``x01x 0011``, operation enabled ``x01x 0111``, quick stop active ``x00x 0111``, fault reaction
    active ``x0xx 1111``, fault ``x0xx 1000``.
    """

    NOT_READY_TO_SWITCH_ON = 0x0000
    SWITCH_ON_DISABLED = 0x0250
    READY_TO_SWITCH_ON = 0x0231
    SWITCHED_ON = 0x0233
    OPERATION_ENABLED = 0x0237
    QUICK_STOP_ACTIVE = 0x0217
    FAULT_REACTION_ACTIVE = 0x021F
    FAULT = 0x0218


def power_state(statusword: int) -> PowerState:
    """Decode the power state from a statusword with the CiA 402 masks.

    :raises ValueError: if the statusword matches no state.
    """
    if statusword & 0x004F == 0x0000:
        return PowerState.NOT_READY_TO_SWITCH_ON
    if statusword & 0x004F == 0x0040:
        return PowerState.SWITCH_ON_DISABLED
    if statusword & 0x006F == 0x0021:
        return PowerState.READY_TO_SWITCH_ON
    if statusword & 0x006F == 0x0023:
        return PowerState.SWITCHED_ON
    if statusword & 0x006F == 0x0027:
        return PowerState.OPERATION_ENABLED
    if statusword & 0x006F == 0x0007:
        return PowerState.QUICK_STOP_ACTIVE
    if statusword & 0x004F == 0x000F:
        return PowerState.FAULT_REACTION_ACTIVE
    if statusword & 0x004F == 0x0008:
        return PowerState.FAULT
    raise ValueError(f"statusword 0x{statusword:04X} matches no CiA 402 power state")


def names_for_node(node_id: int) -> dict[str, str]:
    """Message names of drive node *node_id*, keyed by role.

    :raises ValueError: for a node the DBC does not define.
    """
    if node_id not in DRIVE_NODE_IDS:
        raise ValueError(f"drive node {node_id} is not in the DBC (valid: {DRIVE_NODE_IDS})")
    return {
        "emcy": f"EMCY_{node_id}",
        "encoders": f"ENCODERS_{node_id}",
        "joint_position": f"JOINT_POSITION_{node_id}",
        "status": f"STATUS_{node_id}",
        "torque_command": f"TORQUE_COMMAND_{node_id}",
        "controlword": f"CONTROLWORD_{node_id}",
        "heartbeat": f"HEARTBEAT_{node_id}",
        "sdo_request": f"SDO_REQUEST_{node_id}",
        "sdo_response": f"SDO_RESPONSE_{node_id}",
    }
