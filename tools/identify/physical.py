"""The SEA's stiffness K and link inertia M, where the data determines them.

The link fit (:mod:`canrig.tools.identify.fit`) gives ``omega^2 = (K + G cos q0) / M`` and, when
the motor moved, the static gain ``g = K / (K + G cos q0)``: ratios only (``K/M = g omega^2``).
Positions alone cannot fix the scale; the torque can. The motor equation (eq. 2 of Yin et al.
2018, with the rig's friction model)

    J theta'' + b theta' + Fc sgn(theta') + K (theta - q) = tau

is linear in ``(J, b, Fc, K)``. ``tau`` is the target torque of the TORQUE_COMMAND frames (it acts
from the next SYNC to the one after); ``theta''`` is the second difference of the motor encoder,
``theta'`` the central difference, and the twist ``theta - q`` is measured by both encoders. Each
sample gives ``(tau[k-2] + tau[k-1]) / 2 = J D2theta[k] / T^2 + b Dtheta[k] / (2T) + Fc sgn + K
(theta[k] - q[k])`` (exact for the inertia of a double integrator under piecewise constant
torque). Both sides pass through the same zero-phase low-pass filter (which removes encoder noise
without biasing a linear regression), samples where the motor is nearly at rest are dropped (its
friction is then anywhere in ``[-Fc, Fc]``, not ``Fc sgn``), and ordinary least squares with the
Newey-West covariance of :mod:`~canrig.tools.identify.fit` gives ``K`` and its interval. Then::

    M = K / (g omega^2)                         (g determined), or
    M = K (1 + psi0 cot q0) / omega^2          (motor held: psi0 = the static twist at q0,
                                                 G sin q0 = K psi0 at rest)

**What this cannot do.** ``K`` is in the unit the bus carries torque in: a drive whose torque
scaling, torque constant or friction differs from the model gives a ``K`` off by as much. A trace
without motion (only a ring with the motor held) does not determine ``K``; ``determined`` says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

from canrig.tools.identify.fit import Estimate, ModeFit, _hac_covariance
from canrig.tools.identify.series import SeaSeries

__all__ = ["MotorFit", "Physical", "fit_motor", "physical_parameters"]

#: Relative 95 % half-width up to which an estimate counts as determined by the data.
DETERMINED_REL = 0.10


@dataclass(frozen=True)
class MotorFit:
    """Least-squares estimates of the motor equation's parameters."""

    stiffness_nm_per_rad: Estimate
    motor_inertia_kg_m2: Estimate
    viscous_nm_s_per_rad: Estimate
    coulomb_nm: Estimate
    samples: int
    rms_residual_nm: float


@dataclass(frozen=True)
class Physical:
    """K and M with how they were obtained and whether the data determines them."""

    stiffness: Estimate | None
    link_inertia: Estimate | None
    #: ``gain`` (from the static gain of the fit) or ``static_twist`` (from the equilibrium).
    inertia_route: str | None
    determined: bool
    note: str
    motor: MotorFit | None


def fit_motor(s: SeaSeries, period_s: float, *, cutoff_hz: float = 20.0, rest_rad_s: float = 0.02) -> MotorFit | None:
    """Regress the motor equation over every tick with a torque command (``None`` if too few
    moving samples remain: fewer than 200)."""
    ticks = s.tick
    n0, n1 = int(ticks[0]), int(ticks[-1])
    n = n1 - n0 + 1
    if n < 400 or s.cmd_tick.size < 400:
        return None
    grid = np.arange(n0, n1 + 1)
    theta = np.interp(grid, ticks, s.theta_rad)
    q = np.interp(grid, ticks, s.q_rad)
    cmd = np.full(n, np.nan)
    inside = (s.cmd_tick >= n0) & (s.cmd_tick <= n1)
    cmd[s.cmd_tick[inside] - n0] = s.cmd_torque_nm[inside]
    t2 = period_s * period_s
    # row k (1 <= k <= n-2): torque applied over [k-1, k+1] is the mean of the commands of k-2, k-1
    k = np.arange(2, n - 1)
    y = 0.5 * (cmd[k - 2] + cmd[k - 1])
    acc = (theta[k + 1] - 2.0 * theta[k] + theta[k - 1]) / t2
    vel = (theta[k + 1] - theta[k - 1]) / (2.0 * period_s)
    twist = theta[k] - q[k]
    good = np.isfinite(y)
    if good.sum() < 400:
        return None
    cutoff_hz = min(cutoff_hz, 0.2 / period_s)  # at most 40 % of Nyquist (low control rates)
    b, a = signal.butter(2, cutoff_hz * 2.0 * period_s)
    vel_f = signal.filtfilt(b, a, vel)
    moving = np.abs(vel_f) > rest_rad_s
    # drop a margin around every rest sample (the filter spreads them)
    margin = round(0.5 / (cutoff_hz * period_s))
    still = np.convolve((~moving).astype(float), np.ones(2 * margin + 1), mode="same") > 0
    sgn = np.sign(vel_f)
    rows = [acc, vel, sgn, twist]
    yf = signal.filtfilt(b, a, np.where(good, y, 0.0))
    xf = [signal.filtfilt(b, a, r) for r in rows]
    keep = good & ~still
    keep[: 3 * margin] = False
    keep[-3 * margin :] = False
    if keep.sum() < 200:
        return None
    x = np.column_stack([r[keep] for r in xf])
    yy = yf[keep]
    beta, *_ = np.linalg.lstsq(x, yy, rcond=None)
    res = yy - x @ beta
    cov, _lags, _rho = _hac_covariance(x, res)
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    return MotorFit(
        stiffness_nm_per_rad=Estimate(float(beta[3]), float(sd[3])),
        motor_inertia_kg_m2=Estimate(float(beta[0]), float(sd[0])),
        viscous_nm_s_per_rad=Estimate(float(beta[1]), float(sd[1])),
        coulomb_nm=Estimate(float(beta[2]), float(sd[2])),
        samples=int(keep.sum()),
        rms_residual_nm=float(math.sqrt(np.mean(res * res))),
    )


def _determined(e: Estimate | None) -> bool:
    return e is not None and e.value > 0 and _half_width(e) <= DETERMINED_REL * e.value


def _half_width(e: Estimate) -> float:
    """Half-width of the 95 % interval."""
    return 0.5 * (e.ci95[1] - e.ci95[0])


def physical_parameters(fit: ModeFit, s: SeaSeries, period_s: float) -> Physical:
    """K (from the torque) and M (from K and the mode), or why not."""
    motor = fit_motor(s, period_s)
    if motor is None or not _determined(motor.stiffness_nm_per_rad):
        why = (
            "the motor barely moved: the torque balance needs motion"
            if motor is None
            else f"the torque regression leaves K uncertain (K = {motor.stiffness_nm_per_rad.value:.3g} ± "
            f"{_half_width(motor.stiffness_nm_per_rad):.2g} Nm/rad)"
        )
        return Physical(None, None, None, False, f"K and M not determined: {why}", motor)
    k = motor.stiffness_nm_per_rad
    w = fit.omega_n
    rel_k, rel_w = k.std / k.value, w.std / w.value
    if fit.gain is not None and _determined(fit.gain):
        g = fit.gain
        m = k.value / (g.value * w.value**2)
        rel = math.sqrt(rel_k**2 + (g.std / g.value) ** 2 + (2.0 * rel_w) ** 2)
        route = "gain"
    else:
        q0 = fit.operating_point_rad
        if abs(math.sin(q0)) < 0.05:
            return Physical(
                k,
                None,
                None,
                False,
                "M not determined: the motor was held near q = 0, where the twist gives no G",
                motor,
            )
        psi = float(np.nanmean(fit.theta_rad - fit.q_rad))
        m = k.value * (1.0 + psi / math.tan(q0)) / w.value**2
        rel = math.sqrt(rel_k**2 + (2.0 * rel_w) ** 2)
        route = "static_twist"
    inertia = Estimate(m, m * rel)
    ok = _determined(inertia)
    note = (
        f"K from the torque balance of the motor ({motor.samples} moving samples), M = "
        + ("K / (g omega^2)" if route == "gain" else "K (1 + psi0 cot q0) / omega^2 (static twist)")
        + ("" if ok else "; M uncertain")
    )
    return Physical(k, inertia, route, ok, note, motor)
