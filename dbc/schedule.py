"""The frame schedule the DBC declares: which plant's bus carries a message, every how many SYNCs.

Two message attributes of ``canrig.dbc`` hold it, so both ends (and the bus-load budget in
``tools``) read one source of truth:

``CanrigPlants`` (string)
    comma-separated plants whose bus carries the message (``"sea,arm2"``); empty: none yet;
``CanrigEverySyncs`` (int)
    the message goes out on every N-th SYNC (1: every tick, 10: ticks 0, 10, 20, ...);
    0: only on events (start-up, a power-state change, a fault).

The rig's ``status_every``/``heartbeat_every`` and the controller's ``heartbeat_every`` take
their defaults from here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from cantools.database.can import Message

from canrig.dbc import DBC_PATH, load_database
from canrig.dbc.errors import ContractError

__all__ = ["ScheduledMessage", "cyclic_schedule", "every_syncs", "plant_messages", "plants"]

PLANTS_ATTRIBUTE = "CanrigPlants"
EVERY_ATTRIBUTE = "CanrigEverySyncs"


@dataclass(frozen=True)
class ScheduledMessage:
    """One message of a plant's bus, as the DBC declares it.

    :ivar every_syncs: sent on every this many SYNCs; 0: on events only.
    """

    name: str
    frame_id: int
    length: int
    sender: str
    every_syncs: int


def _attribute(msg: Message, name: str) -> Any:
    attrs = msg.dbc.attributes if msg.dbc is not None else {}
    if name in attrs:
        return attrs[name].value
    specifics = load_database().dbc
    definition = specifics.attribute_definitions.get(name) if specifics is not None else None
    if definition is None:
        raise ContractError(f"{DBC_PATH.name}: no attribute {name!r} defined (BA_DEF_ BO_)")
    return definition.default_value


def _scheduled(msg: Message) -> ScheduledMessage:
    every = _attribute(msg, EVERY_ATTRIBUTE)
    if isinstance(every, bool) or not isinstance(every, int) or every < 0:
        raise ContractError(f"{DBC_PATH.name}: {msg.name}: {EVERY_ATTRIBUTE} = {every!r}: must be an integer >= 0")
    return ScheduledMessage(msg.name, msg.frame_id, msg.length, ",".join(msg.senders), every)


def _plants_of(msg: Message) -> tuple[str, ...]:
    text = _attribute(msg, PLANTS_ATTRIBUTE) or ""
    return tuple(p.strip() for p in str(text).split(",") if p.strip())


def plants() -> tuple[str, ...]:
    """Every plant some message of the DBC names, sorted."""
    return tuple(sorted({p for m in load_database().messages for p in _plants_of(m)}))


def every_syncs(name: str) -> int:
    """``CanrigEverySyncs`` of message *name* (0: event-driven only).

    :raises ContractError: for an unknown message or a malformed attribute.
    """
    try:
        msg = load_database().get_message_by_name(name)
    except KeyError:
        raise ContractError(f"{DBC_PATH.name}: no message named {name!r}") from None
    return _scheduled(msg).every_syncs


def plant_messages(plant: str) -> tuple[ScheduledMessage, ...]:
    """Every message on *plant*'s bus (cyclic and event-driven), in DBC order.

    :raises ContractError: if no message names *plant* (lists the plants that exist).
    """
    out = tuple(_scheduled(m) for m in load_database().messages if plant in _plants_of(m))
    if not out:
        raise ContractError(
            f"{DBC_PATH.name}: no message is scheduled for plant {plant!r} (plants: {', '.join(plants())})"
        )
    return out


def cyclic_schedule(plant: str) -> tuple[ScheduledMessage, ...]:
    """The messages *plant*'s bus carries on a period of SYNCs (``every_syncs >= 1``)."""
    return tuple(m for m in plant_messages(plant) if m.every_syncs >= 1)
