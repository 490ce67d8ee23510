"""What ``canrig drive info`` and ``canrig drive configure --dry-run`` print.

``info`` reads the drive's state and setup over SDO (and its NMT state by node guarding);
``configure`` runs the controller's own bring-up plan (:func:`canrig.firmware_py.bringup.plan`)
against the drive: with ``--dry-run`` it only reads and prints, object by object, what the bring-up
would write as a difference against what the drive holds now, and whether the checks pass.
"""

from __future__ import annotations

from typing import Any

from canrig.dbc.canopen import EmcyCode, StatusBits, power_state
from canrig.dbc.drive_od import describe
from canrig.firmware_py.bringup import BringupRefused, Step, execute
from canrig.tools.drive.link import DriveError, DriveLink

__all__ = ["configure", "info_lines", "value_text"]

_MODES = {0: "no mode", 10: "cyclic synchronous torque", 9: "cyclic synchronous velocity", 8: "cyclic sync. position"}


def value_text(link: DriveLink, index: int, subindex: int, value: Any) -> str:
    """A value as ``0x0250 (592)`` for integers, as text otherwise."""
    if isinstance(value, bool) or not isinstance(value, int):
        return repr(value) if isinstance(value, (bytes, bytearray)) else str(value)
    var = link.var(index, subindex)
    width = max(2, (len(var) if var is not None else 32) // 4)
    return f"0x{value & (1 << 4 * width) - 1:0{width}X} ({value})"


def _maybe(link: DriveLink, index: int, subindex: int = 0) -> Any:
    try:
        return link.read(index, subindex)
    except DriveError as exc:
        return f"unavailable ({str(exc).split(': ', 2)[-1]})"


def _statusword(word: int) -> str:
    try:
        state = power_state(word).name.lower().replace("_", " ")
    except ValueError:
        state = "no CiA 402 state"
    bits = [b.name.lower() for b in StatusBits if b.value and word & b.value and b.name]
    return f"0x{word:04X} {state} ({', '.join(bits) or 'no bits'})"


def _pdo_lines(link: DriveLink) -> list[str]:
    out = []
    for kind, pdo in (("RPDO", link.node.rpdo), ("TPDO", link.node.tpdo)):
        pdo.read(from_od=False)
        for number, m in sorted(pdo.map.items()):
            entries = ", ".join(f"{describe(v.index, v.subindex)} ({v.length} bit)" for v in m.map) or "nothing mapped"
            valid = "valid   " if m.enabled else "disabled"
            deadline = _maybe(link, 0x1400 + number - 1, 5) if kind == "RPDO" else 0
            if isinstance(deadline, int) and deadline:
                entries += f"; deadline {deadline} ms"
            out.append(f"  {kind}{number}  0x{m.cob_id & 0x7FF:03X} {valid} type {m.trans_type:<3}  {entries}")
    return out


def _emcy_text(code: int) -> str:
    """``0x0000FF01 (pdo_crc_error)``: an error history entry (the EMCY error code in its low word)."""
    try:
        return f"0x{code:08X} ({EmcyCode(code & 0xFFFF).name})"
    except ValueError:
        return f"0x{code:08X}"


def _pdo_errors(link: DriveLink) -> str:
    counts = [_maybe(link, 0x2F30, s) for s in (1, 2, 3)]
    if not all(isinstance(c, int) for c in counts):
        return str(next(c for c in counts if not isinstance(c, int)))
    return f"length {counts[0]}, canrig CRC {counts[1]}, canrig SYNC counter {counts[2]} (0x2F30)"


def info_lines(link: DriveLink, guard_timeout_s: float) -> list[str]:
    """The lines of ``canrig drive info``.

    :raises DriveError: if the drive does not answer the first read (device type).
    """
    n = link.node_id
    device = link.read(0x1000)
    state = link.nmt_state(guard_timeout_s)
    ident = [link.read(0x1018, s) for s in (1, 2, 3, 4)]
    name = _maybe(link, 0x1008)
    mode, display = _maybe(link, 0x6060), _maybe(link, 0x6061)
    word = link.read(0x6041)
    reg = link.read(0x1001)
    n_err = _maybe(link, 0x1003, 0)
    history = [link.read(0x1003, s) for s in range(1, int(n_err) + 1)] if isinstance(n_err, int) else []
    period = link.read(0x1006)
    beat = _maybe(link, 0x1017)
    consumer = _maybe(link, 0x1016, 1)
    lines = [
        f"node {n}: {name}",
        f"  NMT state        {state or 'no answer to node guarding'}",
        f"  device type      0x{device:08X} (profile {device & 0xFFFF}, type 0x{device >> 16 & 0xFF:02X})",
        "  identity         "
        f"vendor 0x{ident[0]:08X}  product 0x{ident[1]:08X}  revision 0x{ident[2]:08X}  serial 0x{ident[3]:08X}",
        f"  mode             {mode} {_MODES.get(mode, '') if isinstance(mode, int) else ''} (display {display}); "
        f"supported 0x{int(_maybe(link, 0x6502) or 0):08X}",
        f"  statusword       {_statusword(word)}",
        f"  error register   0x{reg:02X}; error history (last EMCYs, newest first): "
        + (", ".join(_emcy_text(code) for code in history) if history else "empty"),
        f"  PDOs dropped     {_pdo_errors(link)}",
        f"  cycle period     {period} µs ({1e6 / period:g} Hz)"
        if period
        else "  cycle period     0 (no SYNC consumer)",
        f"  heartbeat        producer {beat} ms; consumer "
        + (
            f"node 0x{consumer >> 16 & 0xFF:02X} {consumer & 0xFFFF} ms" if isinstance(consumer, int) else str(consumer)
        ),
        f"  torque           rated {_maybe(link, 0x6076)} mNm, max {_maybe(link, 0x6072)} per mille",
        "  PDO mappings",
        *_pdo_lines(link),
    ]
    return lines


def _final_writes(steps: list[Step]) -> list[Step]:
    """The value each object ends up with (a PDO's COB-ID is written twice: disabled, then valid)."""
    last: dict[tuple[int, int], Step] = {}
    for step in steps:
        if step.op == "write":
            last.pop((step.index, step.subindex), None)
            last[(step.index, step.subindex)] = step
    return list(last.values())


def configure(link: DriveLink, steps: list[Step], dry_run: bool) -> list[str]:
    """Compare (``dry_run``) or apply the bring-up *steps* to the drive.

    :returns: the lines to print.
    :raises DriveError: (apply) the refusal line of the first step the drive refused.
    """
    n = link.node_id
    if not dry_run:
        try:
            execute(link.node.sdo, link.od, n, steps)
        except BringupRefused as exc:
            raise DriveError(str(exc)) from None
        return [f"node {n}: {len(steps)} bring-up steps done, every written object read back"]
    lines = [f"node {n}: what the bring-up would write (current -> planned)"]
    changes = 0
    for step in steps:
        if step.op != "check":
            continue
        got = link.read(step.index, step.subindex)
        ok = isinstance(got, int) and got & step.mask == step.value
        mark = "ok      " if ok else "MISMATCH"
        lines.append(f"  check {mark} {describe(step.index, step.subindex)} = {got:#x} (expected {step.value:#x})")
    for step in _final_writes(steps):
        try:
            got = link.read(step.index, step.subindex)
        except DriveError as exc:
            lines.append(f"  write {describe(step.index, step.subindex)}: {str(exc).split(': ', 2)[-1]}")
            changes += 1
            continue
        if got == step.value:
            lines.append(
                f"  same  {describe(step.index, step.subindex)} = {value_text(link, step.index, step.subindex, got)}"
            )
        else:
            changes += 1
            lines.append(
                f"  write {describe(step.index, step.subindex)}: {value_text(link, step.index, step.subindex, got)}"
                f" -> {value_text(link, step.index, step.subindex, step.value)}"
            )
    lines.append(f"node {n}: {changes} objects would change (dry run: nothing written)")
    return lines
