"""A bus trace decoded through the DBC into per-tick samples of one SEA drive.

Ticks are counted by the SYNC frames: the first SYNC of the (last) run is tick 0, and each later
SYNC advances the tick by the CiA 301 counter difference (a real-time run that skipped periods
jumps the counter; nothing is assumed about time stamps). A drive frame belongs to the tick whose
SYNC counter it carries. ``ENCODERS_n`` gives the motor position (int32 counts, wrapping) and the
link position (single-turn counts), turned into continuous angles in rad with the counts per turn
of the controller's configuration; ``TORQUE_COMMAND_n`` the target torque the controller sent
(it acts from the next SYNC), ``STATUS_n`` the torque the drive reports.

Frames that break the contract (CRC, DLC) are counted and skipped, as the controller would; frames
of other nodes or not in the DBC are ignored. A trace holding several runs (an NMT *start* after
encoder data) keeps the last run.
"""

from __future__ import annotations

import statistics
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field

import can
import numpy as np

from canrig.dbc.canopen import NMT, names_for_node
from canrig.dbc.codec import get_codec
from canrig.dbc.e2e import counter_delta
from canrig.dbc.errors import FrameError
from canrig.firmware_py.feedback import UnwrappedAngle
from canrig.runtime.errors import CanrigError

__all__ = ["SeaSeries", "SeriesError", "decode_sea"]


class SeriesError(CanrigError, ValueError):
    """The trace holds no usable samples of the drive (the message says why): bad input, exit 2."""

    exit_code = 2


@dataclass
class SeaSeries:
    """Per-tick samples of one SEA drive.

    :ivar tick: tick index of each encoder sample (increasing; gaps where a sample is missing).
    :ivar theta_rad: motor position after the gear (rad), continuous.
    :ivar q_rad: link position (rad), continuous, 0 hanging.
    :ivar cmd_tick, cmd_torque_nm: torque commands and the tick each answers (acts from tick + 1).
    :ivar status_tick, status_torque_nm, statusword: the drive's status frames.
    :ivar sync_stamps_s: time stamps of the SYNC frames as recorded (for the rate, when no
        configuration gives it).
    """

    node: int
    tick: np.ndarray
    theta_rad: np.ndarray
    q_rad: np.ndarray
    cmd_tick: np.ndarray
    cmd_torque_nm: np.ndarray
    status_tick: np.ndarray
    status_torque_nm: np.ndarray
    statusword: np.ndarray
    sync_stamps_s: np.ndarray
    syncs: int
    frames: int
    rejected: Counter[str] = field(default_factory=Counter)
    emcy: list[tuple[int, int]] = field(default_factory=list)

    def sync_period_s(self) -> float | None:
        """Median interval between consecutive SYNC time stamps (s), ``None`` with fewer than 3."""
        if self.sync_stamps_s.size < 3:
            return None
        d = np.diff(self.sync_stamps_s)
        d = d[d > 0]
        return float(statistics.median(d.tolist())) if d.size else None


def decode_sea(
    frames: Iterable[can.Message],
    *,
    node: int = 1,
    motor_counts_per_rev: int = 400_000,
    link_counts_per_rev: int = 65_536,
) -> SeaSeries:
    """Decode the SEA drive *node*'s samples from *frames* (in recorded order).

    :raises SeriesError: if the trace holds no encoder frame of *node*.
    """
    codec = get_codec()
    names = names_for_node(node)
    sync = codec["SYNC"]
    nmt = codec["NMT"]
    enc, cmd, status, emcy = (codec[names[r]] for r in ("encoders", "torque_command", "status", "emcy"))
    i_motor, i_load, i_enc_ctr = (enc.signals.index(s) for s in ("motor_position", "load_position", "sync_counter"))
    i_tq, i_cmd_ctr = cmd.signals.index("target_torque"), cmd.signals.index("sync_counter")
    i_sw, i_act = status.signals.index("statusword"), status.signals.index("actual_torque")
    i_code = emcy.signals.index("error_code")
    i_nmt_cmd = nmt.signals.index("command")

    def fresh() -> dict[str, list]:
        return {k: [] for k in ("tick", "motor", "load", "ctick", "ctq", "stick", "stq", "sw", "stamps", "emcy")}

    run = fresh()
    tick = -1
    counter = 0
    syncs = 0
    n = 0
    rejected: Counter[str] = Counter()
    for msg in frames:
        n += 1
        if msg.is_error_frame or msg.is_extended_id or msg.is_remote_frame:
            continue
        fid = msg.arbitration_id
        try:
            if fid == sync.frame_id:
                c = int(sync.decode(msg.data)[0])
                if tick < 0:
                    tick = 0
                else:
                    step = counter_delta(counter, c)
                    if step == 0:
                        rejected["duplicate_sync"] += 1
                        continue
                    tick += step
                counter = c
                syncs += 1
                run["stamps"].append(float(msg.timestamp or 0.0))
            elif fid == nmt.frame_id:
                if int(nmt.decode(msg.data)[i_nmt_cmd]) == int(NMT.start) and run["tick"]:
                    run, tick, counter, syncs = fresh(), -1, 0, 0  # a new run starts: keep the last
            elif fid == enc.frame_id:
                v = enc.decode(msg.data)
                if tick < 0 or int(v[i_enc_ctr]) != counter:
                    rejected["stale"] += 1
                    continue
                if run["tick"] and run["tick"][-1] == tick:
                    rejected["duplicate"] += 1
                    continue
                run["tick"].append(tick)
                run["motor"].append(int(v[i_motor]))
                run["load"].append(int(v[i_load]))
            elif fid == cmd.frame_id:
                v = cmd.decode(msg.data)
                if tick >= 0 and int(v[i_cmd_ctr]) == counter:
                    run["ctick"].append(tick)
                    run["ctq"].append(float(v[i_tq]))
            elif fid == status.frame_id:
                v = status.decode(msg.data)
                run["stick"].append(max(tick, 0))
                run["stq"].append(float(v[i_act]))
                run["sw"].append(int(v[i_sw]))
            elif fid == emcy.frame_id:
                code = int(emcy.decode(msg.data)[i_code])
                if code:
                    run["emcy"].append((max(tick, 0), code))
        except FrameError as exc:
            rejected[exc.reason] += 1
    if not run["tick"]:
        raise SeriesError(f"no {enc.name} frame of node {node} after a SYNC in the trace ({n} frames read)")
    motor = UnwrappedAngle(motor_counts_per_rev, 1 << 32, signed_raw=True)
    link = UnwrappedAngle(link_counts_per_rev, link_counts_per_rev, signed_raw=False)
    return SeaSeries(
        node=node,
        tick=np.asarray(run["tick"], dtype=np.int64),
        theta_rad=np.array([motor.update(c) for c in run["motor"]]),
        q_rad=np.array([link.update(c) for c in run["load"]]),
        cmd_tick=np.asarray(run["ctick"], dtype=np.int64),
        cmd_torque_nm=np.asarray(run["ctq"], dtype=float),
        status_tick=np.asarray(run["stick"], dtype=np.int64),
        status_torque_nm=np.asarray(run["stq"], dtype=float),
        statusword=np.asarray(run["sw"], dtype=np.int64),
        sync_stamps_s=np.asarray(run["stamps"], dtype=float),
        syncs=syncs,
        frames=n,
        rejected=rejected,
        emcy=list(run["emcy"]),
    )
