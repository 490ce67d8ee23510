"""CiA 301 / CiA 402 vocabulary of the contract.

Command and state *values* come from the DBC's value tables, so the DBC stays the single source of
truth; what a value table cannot express (the statusword's bit meanings, CiA 402 state decoding)
is defined here from the standard.
"""

from __future__ import annotations

import enum

from dbc import choices

__all__ = [
    "CONTROLLER_NODE_ID",
    "DRIVE_NODE_IDS",
    "NMT",
    "NmtState",
    "Controlword",
    "PowerState",
    "EmcyCode",
    "StatusBits",
    "power_state",
    "names_for_node",
]

#: Heartbeat node id of the controller (HEARTBEAT_CONTROLLER = 0x700 + 0x7F).
CONTROLLER_NODE_ID = 0x7F
#: Drive node ids the DBC defines.
DRIVE_NODE_IDS = (1, 2)

NMT = enum.IntEnum("NMT", choices("NMT", "command"))
NMT.__doc__ = "NMT command specifiers (CiA 301), from the DBC value table of NMT.command."

NmtState = enum.IntEnum("NmtState", choices("HEARTBEAT_1", "nmt_state"))
NmtState.__doc__ = "NMT states reported in heartbeats, from the DBC."

Controlword = enum.IntEnum("Controlword", choices("CONTROLWORD_1", "controlword"))
Controlword.__doc__ = "CiA 402 controlword commands (low byte), from the DBC."

EmcyCode = enum.IntEnum("EmcyCode", choices("EMCY_1", "error_code"))
EmcyCode.__doc__ = "Emergency error codes (CiA 301) the rig uses, from the DBC."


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
    """CiA 402 power states, with the statusword a drive reports in each (bits 0-6, 9, 4)."""

    NOT_READY_TO_SWITCH_ON = 0x0000
    SWITCH_ON_DISABLED = 0x0250
    READY_TO_SWITCH_ON = 0x0231
    SWITCHED_ON = 0x0233
    OPERATION_ENABLED = 0x0237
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
    }
