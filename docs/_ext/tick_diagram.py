"""The sequence diagram of one tick (``docs/_static/tick-sequence.svg``), drawn with matplotlib.

Drawn when the build starts and written only when it changed, so the committed SVG (which GitHub
shows on the Markdown page too) and the site never disagree. matplotlib is already a dependency of
canrig; the SVG is deterministic (fixed hash salt, no date), needs no JavaScript and no network
to view, unlike a Mermaid diagram rendered in the browser. ``python docs/_ext/tick_diagram.py``
draws it without Sphinx.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

OUT = Path(__file__).resolve().parent.parent / "_static" / "tick-sequence.svg"

CTRL, BUS, RIG = 2.0, 5.2, 8.4
CTRL_COLOR, RIG_COLOR, BUS_COLOR = "#1f5f99", "#8a4b08", "#555555"


def draw() -> bytes:
    """The diagram as SVG bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    matplotlib.rcParams.update({"svg.hashsalt": "canrig-tick", "svg.fonttype": "path", "font.size": 9})
    fig, ax = plt.subplots(figsize=(9.2, 8.4))
    ax.set_xlim(-0.1, 10.6)
    ax.set_ylim(21.6, -0.9)
    ax.axis("off")

    for x, name, sub, color in (
        (CTRL, "controller", "firmware_py: SYNC producer", CTRL_COLOR),
        (BUS, "CAN bus", "python-can: virtual, remote, socketcan", BUS_COLOR),
        (RIG, "rig / drive", "rig_sim or a CiA 402 drive", RIG_COLOR),
    ):
        ax.text(x, -0.35, name, ha="center", va="center", weight="bold", color=color, fontsize=10)
        ax.text(x, 0.25, sub, ha="center", va="center", color=color, fontsize=7.5)
        ax.plot([x, x], [0.6, 21.3], color=color, lw=0.8, ls=(0, (4, 3)), zorder=0)

    def message(y: float, src: float, dst: float, label: str, color: str, note: str = "") -> None:
        ax.annotate("", xy=(dst, y), xytext=(src, y), arrowprops={"arrowstyle": "-|>", "color": color, "lw": 1.3})
        ax.text((src + dst) / 2, y - 0.22, label, ha="center", va="bottom", color=color, fontsize=8.5)
        if note:
            ax.text((src + dst) / 2, y + 0.2, note, ha="center", va="top", color="#666666", fontsize=7)

    def box(x: float, y0: float, y1: float, lines: list[str], color: str, width: float = 3.7) -> None:
        ax.add_patch(
            plt.Rectangle((x - width / 2, y0), width, y1 - y0, facecolor="white", edgecolor=color, lw=1.0, zorder=2)
        )
        ax.text(x, (y0 + y1) / 2, "\n".join(lines), ha="center", va="center", color=color, fontsize=7.8, zorder=3)

    def mark(y: float, text: str) -> None:
        ax.plot([-0.1, 10.5], [y, y], color="#bbbbbb", lw=0.6, zorder=0)
        ax.text(-0.1, y - 0.12, text, ha="left", va="bottom", color="#777777", fontsize=7.5)

    mark(1.2, "tick k: t(k) = k T in lockstep (simulated), t0 + k T on the monotonic clock in real time")
    message(2.0, CTRL, RIG, "SYNC k  (counter k % 240 + 1)", CTRL_COLOR)
    box(
        RIG,
        2.5,
        5.0,
        [
            "physics: RK4 over [t(k-1), t(k)]",
            "with the torque latched at SYNC k-1",
            "",
            "latch the newest valid command",
            "(command k-1) for [t(k), t(k+1)]",
        ],
        RIG_COLOR,
    )
    box(RIG, 5.3, 6.1, ["sample the encoders at t(k)"], RIG_COLOR)
    message(6.8, RIG, CTRL, "STATUS_n  (every 10th SYNC and on change)", RIG_COLOR)
    message(
        7.8,
        RIG,
        CTRL,
        "ENCODERS_n / JOINT_POSITION_n  (last)",
        RIG_COLOR,
        "SYNC counter k + CRC-8: a frame of another tick is stale, rejected",
    )
    box(
        CTRL,
        8.6,
        11.4,
        [
            "decode + check (CRC, DLC, counter,",
            "plausibility)",
            "estimate -> plan -> law -> limit",
            "",
            "pure: the controller's clock is",
            "injected, no wall clock read",
        ],
        CTRL_COLOR,
        3.7,
    )
    message(12.1, CTRL, RIG, "TORQUE_COMMAND_n  (tick k, counter k)", CTRL_COLOR)
    box(RIG, 12.6, 13.8, ["held: the drive applies it", "only from SYNC k+1"], RIG_COLOR)

    ax.text(
        BUS,
        14.6,
        "lockstep: SYNC k+1 as soon as command k is out (as fast as the machine allows)\n"
        "real time: SYNC k+1 at t0 + (k+1) T; a command that arrives after it is late",
        ha="center",
        va="center",
        fontsize=7.8,
        color="#333333",
        bbox={"boxstyle": "round,pad=0.4", "facecolor": "#f4f4f4", "edgecolor": "#cccccc"},
    )

    mark(15.6, "tick k+1")
    message(16.4, CTRL, RIG, "SYNC k+1", CTRL_COLOR)
    box(
        RIG,
        16.9,
        19.1,
        ["physics over [t(k), t(k+1)]", "with command k-1", "latch command k: it acts over", "[t(k+1), t(k+2)]"],
        RIG_COLOR,
    )
    message(19.9, RIG, CTRL, "ENCODERS_n (tick k+1)", RIG_COLOR)
    ax.text(
        BUS,
        20.9,
        "a command acts one period after the sample it answers, as on a real drive",
        ha="center",
        va="center",
        fontsize=8,
        style="italic",
        color="#333333",
    )

    buf = io.BytesIO()
    fig.savefig(buf, format="svg", bbox_inches="tight", metadata={"Date": None, "Creator": None})
    plt.close(fig)
    return buf.getvalue()


def write(path: Path = OUT) -> bool:
    """Draw the diagram into *path* if it differs from what is there; ``True`` if written."""
    data = draw()
    if path.exists() and path.read_bytes() == data:
        return False
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return True


def _builder_inited(app: Any) -> None:
    write()


def setup(app: Any) -> dict[str, Any]:
    app.connect("builder-inited", _builder_inited)
    return {"parallel_read_safe": True, "parallel_write_safe": True, "version": "1"}


if __name__ == "__main__":
    print(f"{OUT}: {'written' if write() else 'unchanged'}")
