"""Which part of a trace identifies the mode: near one operating point, to the end.

The fit linearises ``G sin q`` about the window's operating point, so the window must keep the
link near one: :func:`auto_window` takes the longest tail of the run in which the motor stays
within *motor_band_rad* of where it ends (the link's equilibrium then moves by less than about
0.8 of that) and the link within *link_band_rad* of its final position (the ring's amplitude).
Motion inside the window is allowed: the fit is driven by the measured motor position.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from canrig.runtime.errors import CanrigError

__all__ = ["DEFAULT_LINK_BAND_RAD", "DEFAULT_MOTOR_BAND_RAD", "Window", "WindowError", "auto_window", "select"]

#: Motor band of the automatic window (rad): 0.05 rad moves the link's equilibrium by about 2.3 deg.
DEFAULT_MOTOR_BAND_RAD = 0.05
#: Link band of the automatic window (rad, 8.6 deg): the ring's amplitude the linearisation tolerates.
DEFAULT_LINK_BAND_RAD = 0.15


class WindowError(CanrigError, ValueError):
    """No usable window (the message says why; exit 1)."""

    exit_code = 1


@dataclass(frozen=True)
class Window:
    """Sample range ``[start, stop)`` of the series and how it was chosen."""

    start: int
    stop: int
    how: str


def _settled_from(x: np.ndarray, ref: float, band: float) -> int:
    outside = np.nonzero(np.abs(x - ref) > band)[0]
    return int(outside[-1]) + 1 if outside.size else 0


def auto_window(
    theta_rad: np.ndarray,
    q_rad: np.ndarray,
    *,
    motor_band_rad: float = DEFAULT_MOTOR_BAND_RAD,
    link_band_rad: float = DEFAULT_LINK_BAND_RAD,
) -> Window:
    """The longest tail near the final operating point (see the module docstring).

    The references are the medians over the last quarter of the samples.
    """
    n = theta_rad.size
    tail = slice(n - max(n // 4, 1), n)
    start = max(
        _settled_from(theta_rad, float(np.median(theta_rad[tail])), motor_band_rad),
        _settled_from(q_rad, float(np.median(q_rad[tail])), link_band_rad),
    )
    return Window(
        start,
        n,
        f"automatic: the motor within {motor_band_rad:g} rad and the link within {link_band_rad:g} rad "
        "of where they end",
    )


def select(t_s: np.ndarray, t0: float | None, t1: float | None) -> Window:
    """The samples with ``t0 <= t <= t1`` (either bound open when ``None``).

    :raises WindowError: if none fall inside.
    """
    lo = -np.inf if t0 is None else t0 - 1e-9
    hi = np.inf if t1 is None else t1 + 1e-9
    idx = np.nonzero((t_s >= lo) & (t_s <= hi))[0]
    if idx.size == 0:
        raise WindowError(f"no samples between {t0} s and {t1} s (the trace covers {t_s[0]:.3f} .. {t_s[-1]:.3f} s)")
    lo_text = "the start" if t0 is None else f"{t0:g} s"
    hi_text = "the end" if t1 is None else f"{t1:g} s"
    return Window(int(idx[0]), int(idx[-1]) + 1, f"given: {lo_text} to {hi_text}")
