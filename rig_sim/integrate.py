"""Fixed-step explicit Runge-Kutta (RK4) with sub-steps, on plain Python floats.

The rig integrates only when a SYNC arrives, over exactly the SYNC period, so the physics is a
pure function of (state, torque, period, sub-steps): deterministic and independent of wall time.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

__all__ = ["Rhs", "integrate", "rk4_step"]

#: Right-hand side ``f(t, x, u) -> x'`` of an ODE with input *u* held constant over a step.
Rhs = Callable[[float, Sequence[float], Sequence[float]], Sequence[float]]


def rk4_step(f: Rhs, t: float, x: Sequence[float], u: Sequence[float], h: float) -> list[float]:
    """One classical RK4 step of size *h* (s) with input *u* held (zero-order hold)."""
    n = len(x)
    k1 = f(t, x, u)
    x2 = [x[i] + 0.5 * h * k1[i] for i in range(n)]
    k2 = f(t + 0.5 * h, x2, u)
    x3 = [x[i] + 0.5 * h * k2[i] for i in range(n)]
    k3 = f(t + 0.5 * h, x3, u)
    x4 = [x[i] + h * k3[i] for i in range(n)]
    k4 = f(t + h, x4, u)
    h6 = h / 6.0
    return [x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in range(n)]


def integrate(f: Rhs, t: float, x: Sequence[float], u: Sequence[float], dt: float, substeps: int) -> list[float]:
    """Advance *x* from *t* over *dt* seconds in *substeps* equal RK4 steps.

    :raises ValueError: if *substeps* < 1 or *dt* <= 0.
    """
    if substeps < 1:
        raise ValueError(f"substeps = {substeps}: must be >= 1")
    if not dt > 0.0:
        raise ValueError(f"dt = {dt}: must be > 0")
    h = dt / substeps
    state = list(x)
    for i in range(substeps):
        state = rk4_step(f, t + i * h, state, u, h)
    return state
