"""One identification from a trace: decode, choose the window, fit, derive K and M, retune.

:func:`identify_frames` is pure (frames in, :class:`Identification` out); :func:`identify_trace`
reads the file with :func:`canrig.tools.trace.reader.read_trace` first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can
import numpy as np

from canrig.firmware_py.plan.fir import FirParams
from canrig.firmware_py.plan.zvdd import ZvddParams
from canrig.tools.identify.fit import FitError, LogDecrement, ModeFit, fit_mode, log_decrement, ring_rad, spectrum
from canrig.tools.identify.physical import Physical, physical_parameters
from canrig.tools.identify.series import SeaSeries, decode_sea
from canrig.tools.identify.tuning import DEFAULT_MARGIN, Tuning, tune
from canrig.tools.identify.window import Window, WindowError, auto_window, select
from canrig.tools.trace.reader import read_trace

__all__ = ["MIN_CYCLES", "Identification", "Settings", "identify_frames", "identify_trace"]

#: Fewer periods of the mode in the window than this and the fit is refused.
MIN_CYCLES = 2.0


@dataclass(frozen=True)
class Settings:
    """What the analysis needs besides the frames (from the configuration and the flags)."""

    node: int = 1
    motor_counts_per_rev: int = 400_000
    link_counts_per_rev: int = 65_536
    #: Control (SYNC) rate; ``None``: from the SYNC frames' time stamps.
    rate_hz: float | None = None
    rate_source: str = "configuration"
    #: Window bounds (s); both ``None``: automatic.
    window: tuple[float | None, float | None] = (None, None)
    margin: float = DEFAULT_MARGIN
    fir: FirParams = field(default_factory=FirParams)
    zvdd: ZvddParams = field(default_factory=ZvddParams)


@dataclass
class Identification:
    """Everything ``identify.json``, ``identified.toml`` and the plot are made of."""

    series: SeaSeries
    period_s: float
    rate_source: str
    window: Window
    fit: ModeFit
    logdec: LogDecrement | None
    physical: Physical
    tuning: Tuning
    spectrum_rad_s: np.ndarray
    spectrum_amp_rad: np.ndarray
    spectrum_peak_rad_s: float
    settings: Settings
    warnings: list[str] = field(default_factory=list)
    source: dict[str, Any] = field(default_factory=dict)


def _period(s: SeaSeries, settings: Settings, warnings: list[str]) -> tuple[float, str]:
    if settings.rate_hz is not None:
        return 1.0 / settings.rate_hz, settings.rate_source
    period = s.sync_period_s()
    if period is None:
        raise FitError("the trace has too few SYNC frames to tell the control rate; give --rate or --config")
    spread = float(np.std(np.diff(s.sync_stamps_s))) / period
    if spread > 0.1:
        warnings.append(
            f"SYNC time stamps are irregular ({100 * spread:.0f} % spread): a lockstep run recorded by "
            "another logger? the rate read from them may be wrong; give --rate or --config"
        )
    return period, f"SYNC time stamps (median interval {1e3 * period:.4g} ms)"


def identify_frames(frames: list[can.Message], settings: Settings) -> Identification:
    """Identify the link mode from *frames* (recorded order).

    :raises SeriesError: no encoder frames of the node.
    :raises WindowError: the window holds no samples.
    :raises FitError: the window cannot identify a mode.
    """
    warnings: list[str] = []
    s = decode_sea(
        frames,
        node=settings.node,
        motor_counts_per_rev=settings.motor_counts_per_rev,
        link_counts_per_rev=settings.link_counts_per_rev,
    )
    period, rate_source = _period(s, settings, warnings)
    t = s.tick * period
    t0, t1 = settings.window
    win = auto_window(s.theta_rad, s.q_rad) if t0 is None and t1 is None else select(t, t0, t1)
    sl = slice(win.start, win.stop)
    if win.stop - win.start < 50:
        raise WindowError(
            f"the window ({win.how}) holds {win.stop - win.start} samples from {t[win.start]:.3f} s: "
            "the run ends before the link settles near an operating point; choose one with --window T0:T1"
        )
    fit = fit_mode(t[sl], s.theta_rad[sl], s.q_rad[sl], period)
    if fit.cycles < MIN_CYCLES:
        raise FitError(
            f"the window {fit.window_s[0]:.3f}-{fit.window_s[1]:.3f} s holds {fit.cycles:.1f} periods of the "
            f"mode found ({fit.omega_n.value:.3g} rad/s); at least {MIN_CYCLES:g} are needed"
        )
    ring = float(np.nanmax(np.abs(ring_rad(fit))))
    counts = ring * settings.link_counts_per_rev / (2.0 * math.pi)
    if counts < 3.0:
        warnings.append(f"the ring is only {counts:.1f} link-encoder counts: quantisation limits the damping estimate")
    if fit.gain is None:
        warnings.append("the motor was held in the window: the static gain (and K/M through it) is not determined")
    rel_z = fit.zeta.std * 1.96 / fit.zeta.value if fit.zeta.value > 0 else math.inf
    if rel_z > 0.2:
        warnings.append(f"the damping ratio's 95 % interval is ±{100 * rel_z:.0f} % of its value")
    phys = physical_parameters(fit, s, period)
    tuning = tune(fit.omega_n.value, settings.fir, settings.zvdd, settings.margin)
    if tuning.fir_worst_after > 0.05:
        warnings.append(
            f"the FIR-DF with N = {settings.fir.n}, Tp = {settings.fir.tp_s:g} s leaves up to "
            f"{100 * tuning.fir_worst_after:.0f} % of the mode's residual at the best omega_C; "
            "a longer Tp or more taps would be needed"
        )
    if s.rejected:
        warnings.append("frames skipped: " + ", ".join(f"{k} {v}" for k, v in sorted(s.rejected.items())))
    om, amp, peak = spectrum(fit)
    return Identification(
        series=s,
        period_s=period,
        rate_source=rate_source,
        window=win,
        fit=fit,
        logdec=log_decrement(fit),
        physical=phys,
        tuning=tuning,
        spectrum_rad_s=om,
        spectrum_amp_rad=amp,
        spectrum_peak_rad_s=peak,
        settings=settings,
        warnings=warnings,
    )


def identify_trace(path: str | Path, settings: Settings) -> Identification:
    """:func:`identify_frames` on the trace file *path* (any format :func:`read_trace` reads).

    :raises TraceError: the file cannot be read (names file and line).
    """
    frames = [f.msg for f in read_trace(path)]
    ident = identify_frames(frames, settings)
    ident.source["trace"] = str(path)
    return ident
