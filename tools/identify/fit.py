"""The link's vibration mode from its measured motion: an output-error fit of the link equation
driven by the measured motor position, by separable nonlinear least squares.

The SEA's link (eq. 1 of Yin et al. 2018) ``M q'' + C q' + G sin q = K (theta - q)``, linearised
about the operating point of the window, is a second-order system driven by the motor position::

    q'' + 2 zeta omega q' + omega^2 q = omega^2 (g theta + c0)

    omega = sqrt((K + G cos q0) / M),   zeta = C / (2 M omega),   g = K / (K + G cos q0)

It holds whatever the motor does, so the controller never enters the model: ``theta`` is measured
(the motor encoder, 400 000 counts per turn, is 6 times finer than the link's). Sampled at the
SYNC, with ``theta`` linear between samples (first-order hold, exact discretisation), the link
position in the window is

    q_k = c + g y_k(omega, zeta) + exp(-sigma t_k) (a1 cos(omega_d t_k) + a2 sin(omega_d t_k))

where ``y`` is the response to ``theta - theta_0`` from rest, ``sigma = zeta omega`` and
``omega_d = omega sqrt(1 - zeta^2)``: the offset ``c``, the static gain ``g`` and the free ring
``a1, a2`` (any initial state) enter linearly. For each ``(omega, zeta)`` they are solved by linear
least squares (variable projection); ``(omega, zeta)`` are found by a grid search over 0.5 rad/s
to a tenth of the Nyquist frequency and refined by :func:`scipy.optimize.least_squares`. With the
motor held (``theta`` constant) ``g`` drops out and the fit is the classical damped-sinusoid fit of
a free decay.

Confidence intervals come from the Jacobian of all six parameters with a heteroscedasticity- and
autocorrelation-consistent covariance (VAR(1)-prewhitened Newey-West, Bartlett kernel, bandwidth
by Andrews' AR(1) plug-in rule): the residuals of quantised encoder data are strongly correlated
from one sample to the next, and the plain ``s^2 (J^T J)^-1`` would understate the spread several
times. They describe the estimation noise, not the error of the linearisation or of the model.

A log-decrement estimate (successive peaks of the free ring) is computed alongside as a
cross-check, and the spectrum of the window for the plot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize, signal

from canrig.runtime.errors import CanrigError

__all__ = [
    "Z95",
    "Estimate",
    "FitError",
    "LogDecrement",
    "ModeFit",
    "fit_mode",
    "log_decrement",
    "ring_rad",
    "spectrum",
]

#: Two-sided 95 % quantile of the standard normal distribution.
Z95 = 1.959963984540054


class FitError(CanrigError, ValueError):
    """The window cannot identify a mode (too short, no ring, no convergence): the message says why;
    the data was read but identifies nothing (exit 1)."""

    exit_code = 1


@dataclass(frozen=True)
class Estimate:
    """A value with its standard error; ``ci95`` is value +/- 1.96 standard errors."""

    value: float
    std: float

    @property
    def ci95(self) -> tuple[float, float]:
        """The 95 % confidence interval ``(low, high)``."""
        return (self.value - Z95 * self.std, self.value + Z95 * self.std)

    def to_json(self, digits: int = 6) -> dict[str, object]:
        """``{"value", "ci95": [low, high], "std"}``, rounded to *digits* significant digits."""
        lo, hi = self.ci95
        return {
            "value": _sig(self.value, digits),
            "ci95": [_sig(lo, digits), _sig(hi, digits)],
            "std": _sig(self.std, 3),
        }


def _sig(x: float, digits: int) -> float:
    return float(f"{x:.{digits}g}") if math.isfinite(x) else x


@dataclass
class ModeFit:
    """The identified mode and everything needed to show how well it fits.

    Arrays cover the window tick by tick (``nan`` in ``q_rad`` where a sample is missing).
    """

    omega_n: Estimate
    zeta: Estimate
    omega_d: Estimate
    decay_rate: Estimate
    #: Static gain theta -> q; ``None`` when the motor did not move enough to determine it.
    gain: Estimate | None
    offset_rad: float
    period_s: float
    t_s: np.ndarray
    q_rad: np.ndarray
    theta_rad: np.ndarray
    model_rad: np.ndarray
    free_rad: np.ndarray
    residual_rad: np.ndarray
    samples: int
    missing: int
    rms_residual_rad: float
    lag1_autocorrelation: float
    hac_lags: int
    evaluations: int

    @property
    def window_s(self) -> tuple[float, float]:
        """First and last sample time of the window (s)."""
        return float(self.t_s[0]), float(self.t_s[-1])

    @property
    def operating_point_rad(self) -> float:
        """Mean link position over the window (rad): where the linearisation holds."""
        return float(np.nanmean(self.q_rad))

    @property
    def cycles(self) -> float:
        """Periods of the mode inside the window."""
        return (self.t_s[-1] - self.t_s[0]) * self.omega_d.value / (2.0 * math.pi)


def _forced(u: np.ndarray, omega: float, zeta: float, period_s: float) -> np.ndarray:
    """Response of ``omega^2 / (s^2 + 2 zeta omega s + omega^2)`` (``zeta < 1``) to *u*
    (``u[0] = 0``) from rest, exactly discretised with a first-order hold (*u* linear between
    samples).

    ``x[k+1] = Phi x[k] + Gamma1 u[k] + Gamma2 (u[k+1] - u[k])``, ``y = x_1``, with the closed forms
    ``Phi = exp(A T)``, ``Gamma1 = (Phi - I) A^-1 B`` and
    ``Gamma2 = (A^-2 (Phi - I) - A^-1 T) B / T`` (here ``A^-1 B = -e1``); as a transfer function in
    ``z^-1`` it runs through :func:`scipy.signal.lfilter`.
    """
    t = period_s
    sigma = zeta * omega
    wd = omega * math.sqrt(1.0 - zeta * zeta)
    ex, c, s = math.exp(-sigma * t), math.cos(wd * t), math.sin(wd * t)
    p11, p12 = ex * (c + sigma / wd * s), ex * s / wd
    p21, p22 = -ex * omega * omega / wd * s, ex * (c - sigma / wd * s)
    g1 = (1.0 - p11, -p21)
    g2 = (1.0 + (2.0 * sigma * (p11 - 1.0) + p21) / (omega * omega * t), -(p11 - 1.0) / t)
    d = (g1[0] - g2[0], g1[1] - g2[1])
    num = [g2[0], d[0] - p22 * g2[0] + p12 * g2[1], -p22 * d[0] + p12 * d[1]]
    den = [1.0, -(p11 + p22), p11 * p22 - p12 * p21]
    return signal.lfilter(num, den, u)


class _Model:
    """The design matrix for (omega, zeta) and the variable projection."""

    def __init__(self, t: np.ndarray, u: np.ndarray | None, q: np.ndarray, valid: np.ndarray, period_s: float) -> None:
        self.t, self.u, self.q, self.valid, self.period_s = t, u, q, valid, period_s
        self.qv = q[valid]
        self.evaluations = 0

    def design(self, omega: float, zeta: float) -> np.ndarray:
        sigma = zeta * omega
        wd = omega * math.sqrt(max(1.0 - zeta * zeta, 1e-12))
        env = np.exp(-sigma * self.t)
        cols = [np.ones_like(self.t), env * np.cos(wd * self.t), env * np.sin(wd * self.t)]
        if self.u is not None:
            cols.insert(1, _forced(self.u, omega, zeta, self.period_s))
        self.evaluations += 1
        return np.column_stack(cols)

    def project(self, omega: float, zeta: float) -> tuple[np.ndarray, np.ndarray]:
        """Linear coefficients and the residual (valid samples) at (omega, zeta)."""
        phi = self.design(omega, zeta)[self.valid]
        beta, *_ = np.linalg.lstsq(phi, self.qv, rcond=None)
        return beta, phi @ beta - self.qv


def _bartlett(scores: np.ndarray, lags: int) -> np.ndarray:
    s = scores.T @ scores
    for lag in range(1, lags + 1):
        w = 1.0 - lag / (lags + 1.0)
        g = scores[lag:].T @ scores[:-lag]
        s += w * (g + g.T)
    return s


def _andrews_lags(x: np.ndarray) -> tuple[int, float]:
    """Andrews' (1991) AR(1) plug-in bandwidth for the Bartlett kernel, and the AR(1) coefficient."""
    x0 = x - x.mean()
    denom = float(x0 @ x0)
    rho = float(x0[1:] @ x0[:-1]) / denom if denom > 0 else 0.0
    rho = min(max(rho, -0.99), 0.99)
    alpha = 4.0 * rho * rho / ((1.0 - rho) ** 2 * (1.0 + rho) ** 2)
    return int(min(max(math.ceil(1.1447 * (alpha * x.size) ** (1.0 / 3.0)), 1), x.size // 4)), rho


def _hac_covariance(jac: np.ndarray, res: np.ndarray) -> tuple[np.ndarray, int, float]:
    """Covariance of least-squares parameters under autocorrelated residuals: the sandwich
    ``H^-1 S H^-1`` (``H = J^T J``) with the long-run covariance ``S`` of the scores ``J_k r_k``
    estimated by VAR(1) prewhitening and a Newey-West (Bartlett) kernel on what is left, recoloured
    (Andrews and Monahan 1992; bandwidth by Andrews' AR(1) rule).

    :returns: the covariance, the number of lags, and the residuals' lag-1 autocorrelation.
    """
    scores = jac * res[:, None]
    prev, cur = scores[:-1], scores[1:]
    gram = prev.T @ prev
    a = np.linalg.lstsq(gram, prev.T @ cur, rcond=None)[0].T  # cur ~ a @ prev
    # keep the VAR stable (eigenvalues well inside the unit circle), as Andrews and Monahan do
    ev = np.linalg.eigvals(a)
    if np.max(np.abs(ev)) > 0.97:
        a = a * (0.97 / float(np.max(np.abs(ev))))
    white = cur - prev @ a.T
    lags, _ = _andrews_lags(white @ np.ones(white.shape[1]) if white.shape[1] else white[:, 0])
    s_white = _bartlett(white, lags)
    inv = np.linalg.inv(np.eye(a.shape[0]) - a)
    s = inv @ s_white @ inv.T
    h_inv = np.linalg.pinv(jac.T @ jac)
    _, rho = _andrews_lags(res)
    return h_inv @ s @ h_inv, lags, rho


def _grid_start(model: _Model, omega_lo: float, omega_hi: float) -> tuple[float, float]:
    omegas = np.exp(np.arange(math.log(omega_lo), math.log(omega_hi), 0.02))
    costs = [float(np.sum(model.project(w, 0.05)[1] ** 2)) for w in omegas]
    best = int(np.argmin(costs))
    w0 = float(omegas[best])
    zetas = (0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.4)
    zc = [float(np.sum(model.project(w0, z)[1] ** 2)) for z in zetas]
    return w0, zetas[int(np.argmin(zc))]


def fit_mode(
    t_s: np.ndarray,
    theta_rad: np.ndarray,
    q_rad: np.ndarray,
    period_s: float,
    *,
    use_input: bool | None = None,
    omega_range: tuple[float, float] | None = None,
) -> ModeFit:
    """Fit the link mode to one window of uniformly sampled data.

    :param t_s: sample times (s), multiples of *period_s* apart (gaps = missing samples).
    :param theta_rad: motor position at those times (rad).
    :param q_rad: link position at those times (rad).
    :param period_s: the sampling (SYNC) period (s).
    :param use_input: model the motor position's effect (``None``: when it moved by more than
        a few motor counts).
    :param omega_range: search range for omega (rad/s); default 0.5 rad/s to a tenth of Nyquist.
    :raises FitError: too few samples or cycles, or no convergence.
    """
    ticks = np.rint((np.asarray(t_s) - t_s[0]) / period_s).astype(np.int64)
    n = int(ticks[-1]) + 1
    if ticks.size < 50:
        raise FitError(f"only {ticks.size} samples in the window (at least 50 are needed)")
    t = np.arange(n) * period_s
    valid = np.zeros(n, dtype=bool)
    valid[ticks] = True
    q = np.full(n, np.nan)
    q[ticks] = q_rad
    theta = np.interp(t, ticks * period_s, theta_rad)
    u = theta - theta[0]
    if use_input is None:
        use_input = float(np.ptp(theta)) > 1e-4  # about 6 counts of the 400 000-count motor encoder
    model = _Model(t, u if use_input else None, np.nan_to_num(q), valid, period_s)
    lo, hi = omega_range or (0.5, min(0.1 * math.pi / period_s, 400.0))
    if float(np.ptp(q_rad)) <= 0.0:
        raise FitError("the link did not move in the window: nothing to identify")
    w0, z0 = _grid_start(model, lo, hi)

    def resid(p: np.ndarray) -> np.ndarray:
        return model.project(float(p[0]), float(p[1]))[1]

    sol = optimize.least_squares(
        resid, x0=[w0, z0], bounds=([lo * 0.5, 1e-6], [hi * 2.0, 0.95]), x_scale=[w0, 0.01], xtol=1e-12, ftol=1e-12
    )
    if not sol.success:
        raise FitError(f"the fit did not converge: {sol.message}")
    omega, zeta = float(sol.x[0]), float(sol.x[1])
    beta, res = model.project(omega, zeta)
    phi = model.design(omega, zeta)
    full_model = phi @ beta
    # Jacobian of the model in all parameters: (omega, zeta) by central differences, the linear
    # coefficients analytically (the design columns).
    cols = []
    for i, x in enumerate((omega, zeta)):
        h = 1e-6 * max(abs(x), 1e-3)
        p_hi, p_lo = [omega, zeta], [omega, zeta]
        p_hi[i], p_lo[i] = x + h, x - h
        cols.append((model.design(*p_hi) @ beta - model.design(*p_lo) @ beta) / (2.0 * h))
    jac = np.column_stack([*cols, phi])[valid]
    cov, lags, rho = _hac_covariance(jac, res)
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    cwz = cov[:2, :2]
    root = math.sqrt(1.0 - zeta * zeta)
    grad_wd = np.array([root, -omega * zeta / root])
    grad_sigma = np.array([zeta, omega])
    gain = None
    if use_input:
        gain = Estimate(float(beta[1]), float(sd[3]))
    free_beta = beta[-2:]
    free = phi[:, -2:] @ free_beta
    q_out = np.where(valid, q, np.nan)
    residual = np.where(valid, q - full_model, np.nan)
    return ModeFit(
        omega_n=Estimate(omega, float(sd[0])),
        zeta=Estimate(zeta, float(sd[1])),
        omega_d=Estimate(omega * root, float(math.sqrt(max(grad_wd @ cwz @ grad_wd, 0.0)))),
        decay_rate=Estimate(zeta * omega, float(math.sqrt(max(grad_sigma @ cwz @ grad_sigma, 0.0)))),
        gain=gain,
        offset_rad=float(beta[0]),
        period_s=period_s,
        t_s=t + t_s[0],
        q_rad=q_out,
        theta_rad=theta,
        model_rad=full_model,
        free_rad=free,
        residual_rad=residual,
        samples=int(valid.sum()),
        missing=int(n - valid.sum()),
        rms_residual_rad=float(math.sqrt(np.mean(res * res))),
        lag1_autocorrelation=rho,
        hac_lags=lags,
        evaluations=model.evaluations,
    )


@dataclass(frozen=True)
class LogDecrement:
    """The classical cross-check: peaks of the free ring, ``delta = ln(x_i / x_{i+1})``."""

    peaks: int
    damping_ratio: float
    damped_frequency_rad_s: float


def log_decrement(fit: ModeFit) -> LogDecrement | None:
    """Log decrement of the measured ring after the motor's last move (:func:`ring`).

    Positive peaks, at least 0.7 periods of the fitted mode apart, are located in the data; a
    straight line through ``ln(peak)`` against time gives the decay rate, the peak spacing the
    period. ``None`` with fewer than three usable peaks.
    """
    moved = np.nonzero(np.abs(fit.theta_rad - fit.theta_rad[-1]) > 5e-4)[0]  # 30 motor counts: hunting is not a move
    start = int(moved[-1]) + 1 if moved.size else 0
    ring = np.full(fit.t_s.size, np.nan)
    ring[start:] = ring_rad(fit)[start:]
    period = 2.0 * math.pi / fit.omega_d.value
    filled = np.nan_to_num(ring, nan=0.0)
    idx, _ = signal.find_peaks(filled, distance=max(int(0.7 * period / fit.period_s), 1))
    idx = idx[filled[idx] > 0]
    times, peaks = fit.t_s[idx].tolist(), filled[idx].tolist()
    floor = 2.0 * max(fit.rms_residual_rad, 1e-12)
    keep = [k for k, p in enumerate(peaks) if p > floor]
    if len(keep) < 3:
        return None
    tt, pp = np.asarray(times)[keep], np.log(np.asarray(peaks)[keep])
    slope = float(np.polyfit(tt, pp, 1)[0])
    spacing = float(np.median(np.diff(tt)))
    delta = -slope * spacing
    zeta = delta / math.sqrt(4.0 * math.pi**2 + delta * delta)
    return LogDecrement(peaks=len(keep), damping_ratio=zeta, damped_frequency_rad_s=2.0 * math.pi / spacing)


def ring_rad(fit: ModeFit) -> np.ndarray:
    """The measured link motion about its static equilibrium ``c + g (theta - theta_0)`` (rad):
    the ring, whatever excited it."""
    g = fit.gain.value if fit.gain is not None else 0.0
    return fit.q_rad - fit.offset_rad - g * (fit.theta_rad - fit.theta_rad[0])


def spectrum(fit: ModeFit) -> tuple[np.ndarray, np.ndarray, float]:
    """Amplitude spectrum of the window's ring (:func:`ring_rad`; Hann window, zero-padded):
    ``(omega rad/s, amplitude rad, peak rad/s)``."""
    x = ring_rad(fit)
    x = np.nan_to_num(x - np.nanmean(x))
    w = np.hanning(x.size)
    nfft = 1 << max(12, math.ceil(math.log2(8 * x.size)))
    amp = np.abs(np.fft.rfft(x * w, nfft)) * 2.0 / w.sum()
    om = 2.0 * math.pi * np.fft.rfftfreq(nfft, fit.period_s)
    band = om > 0.5
    peak = float(om[band][int(np.argmax(amp[band]))]) if band.any() else float("nan")
    return om, amp, peak
