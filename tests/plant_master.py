"""A frame-level master for a plant the controller has no application for: the controller's own
bring-up, frames and DBC (``canrig.firmware_py``, ``canrig.dbc``), no law, no ``rig_sim``.

It resets the drives' communication (they boot again), writes the controller's bring-up plan
over SDO (lockstep, the bus layout of the plant's feedback role), starts and enables the drives,
then runs N SYNC ticks with one constant torque per drive, waiting after each SYNC for every
drive's feedback frame of that SYNC, and returns the raw counts each frame carried.

One code path for two transports: a function pair (the in-process rig's ``handle``) or a
python-can bus (a rig process). Run as a script it is a controller process:
``python tests/plant_master.py URL ROLE NODES TICKS TORQUE_NM`` prints a JSON object with the
counts and the modules of ``canrig.rig_sim`` and of plug-ins it has loaded.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable

import can

from canrig.dbc.canopen import FEEDBACK_LAYOUTS, NMT, Controlword, names_for_node
from canrig.dbc.codec import get_codec
from canrig.dbc.drive_od import load_od
from canrig.dbc.e2e import sync_counter
from canrig.firmware_py.bringup import BringupSettings, execute, plan
from canrig.firmware_py.encode import CommandFrames
from canrig.firmware_py.sdo import LoopSdoClient

CODEC = get_codec()
Send = Callable[[can.Message], None]
Recv = Callable[[float], "can.Message | None"]


def run(send: Send, recv: Recv, role: str, nodes: tuple[int, ...], ticks: int, torque_nm: float) -> list[list[int]]:
    """Drive *nodes* through bring-up and *ticks* SYNCs at *torque_nm*; the feedback counts per tick
    (per node in *nodes* order: the frame's position signals, sync counter and CRC left out)."""
    tx = CommandFrames(nodes)
    feedback = {CODEC[names_for_node(n)[role]].frame_id: n for n in nodes}
    status = {CODEC[names_for_node(n)["status"]].frame_id: n for n in nodes}
    clients: dict[int, LoopSdoClient] = {}
    seen: list[can.Message] = []

    def pump(done: Callable[[], bool], timeout_s: float) -> bool:
        end = time.monotonic() + timeout_s
        while not done():
            left = end - time.monotonic()
            if left <= 0:
                return False
            msg = recv(min(left, 0.1))
            if msg is None:
                continue
            n = msg.arbitration_id - 0x580
            if n in clients:
                clients[n].on_response(msg.arbitration_id, bytes(msg.data), 0.0)
            seen.append(msg)
        return True

    cursor = [0]  # frames before it were matched by an earlier wait

    def wait(pred: Callable[[can.Message], bool], what: str) -> None:
        def found() -> bool:
            for i in range(cursor[0], len(seen)):
                if pred(seen[i]):
                    cursor[0] = i + 1
                    return True
            return False

        if not pump(found, 30.0):
            raise TimeoutError(f"not seen within 30 s: {what}")

    send(tx.nmt(NMT.reset_communication))  # the drives boot again, wherever they were
    for n in nodes:
        beat = CODEC[names_for_node(n)["heartbeat"]].frame_id
        wait(lambda m, beat=beat: m.arbitration_id == beat and bytes(m.data) == b"\x00", f"boot-up of node {n}")
    settings = BringupSettings(plant=FEEDBACK_LAYOUTS[role])
    for n in nodes:
        clients[n] = LoopSdoClient(n, load_od(n), send, pump, 5.0)
        steps = plan(settings, n, rate_hz=1000.0, lockstep=True, torque_limit_nm=10.0, controller_heartbeat_every=100)
        execute(clients[n], load_od(n), n, steps)
    send(tx.nmt(NMT.start))
    for word in (Controlword.shutdown, Controlword.switch_on, Controlword.enable_operation):
        for n in nodes:
            send(tx.controlword(n, int(word), 0))
            wait(lambda m, n=n: status.get(m.arbitration_id) == n, f"the statusword of node {n} after {word.name}")
    out: list[list[int]] = []
    for k in range(ticks):
        counter = sync_counter(k)
        send(tx.sync(counter))
        if k % 50 == 0:
            send(tx.heartbeat(5))  # operational: the drives' heartbeat consumer
        got: dict[int, list[int]] = {}

        def answered(m: can.Message, counter: int = counter, got: dict[int, list[int]] = got) -> bool:
            n = feedback.get(m.arbitration_id)
            if n is not None:
                values = CODEC[names_for_node(n)[role]].decode(bytes(m.data))
                if values[-1] == counter:  # (positions..., sync_counter); the codec checks the CRC
                    got[n] = [int(v) for v in values[:-1]]
            return len(got) == len(nodes)

        wait(answered, f"the feedback of SYNC {counter}")
        out.append([c for n in nodes for c in got[n]])
        for n in nodes:
            send(tx.torque(n, torque_nm, counter))
    return out


def main(argv: list[str]) -> int:
    url, role, nodes, ticks, torque = argv
    bus = can.Bus(interface="remote", channel=url)
    try:
        counts = run(bus.send, bus.recv, role, tuple(int(n) for n in nodes.split(",")), int(ticks), float(torque))
    finally:
        bus.shutdown()
    loaded = sorted(m for m in sys.modules if m.startswith(("canrig.rig_sim", "canrig_plugin_")))
    print(json.dumps({"counts": counts, "plant_modules": loaded}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
