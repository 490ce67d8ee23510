"""The drive's power stage: torque to current, Copley's current limits with I²t foldback, the
current rate limit, and the current loop as a first-order lag.

Units are Copley's (Accelnet CANopen objects) and CiA 402's:

- 0x6075 motor rated current (mA) and 0x6076 motor rated torque (mNm): the torque constant the
  drive uses is ``kt = 0x6076 / 0x6075`` (Nm/A). The rig's torques are joint torques (after the
  gear), so ``kt`` is the motor's torque constant times the gear ratio;
- 0x6073 max current (per mille of 0x6075), 0x2110 peak current limit (0.01 A), 0x2111
  continuous current limit (0.01 A), 0x2112 time at peak current limit (ms), 0x2113 current max
  rate of change (mA/s, 0: none);
- 0x2F20 current loop bandwidth (Hz, manufacturer-specific; 0: ideal, the loop settles within a
  SYNC period), 0x2F21 I²t used (per mille of the I²t limit, read-only).

The I²t model is Copley's: the drive integrates ``(i² - Ic²) dt`` (never below 0); when the sum
reaches ``(Ip² - Ic²) tp`` the current is limited to the continuous limit ``Ic`` until the sum
falls again. A demand held at the peak current is therefore delivered for ``tp`` and then folded
back. Everything advances per SYNC by the period the node passes (:meth:`PowerStage.step`): no
clock is read. The current is held over each period (zero-order hold, as the physics integrates a
constant torque per period); the lag is its exact discretisation ``1 - exp(-2 pi f T)``.

:func:`power_on_values` sizes each drive like a real motor and amplifier for the papers' rigs (see
docs/drive.md, "The power stage"); ``[rig.power]`` (:class:`PowerParams`) overrides them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from canrig.runtime.configfile import require

__all__ = ["POWER_OBJECTS", "PowerParams", "PowerStage", "StageRating", "power_on_values", "store_power_on"]

#: The power stage's objects (re-read by the drive whenever one is written).
POWER_OBJECTS = frozenset({0x6073, 0x6075, 0x6076, 0x2110, 0x2111, 0x2112, 0x2113, 0x2F20})


@dataclass(frozen=True)
class StageRating:
    """One drive's power stage, in SI units (what the objects hold, decoded)."""

    #: Torque per ampere at the joint, 0x6076 / 0x6075 (Nm/A).
    torque_constant_nm_per_a: float
    #: Peak current: the smaller of 0x2110 and 0x6073 (A).
    peak_current_a: float
    #: Continuous current limit 0x2111 (A).
    continuous_current_a: float
    #: Time at peak current limit 0x2112 (s).
    peak_time_s: float
    #: Current max rate of change 0x2113 (A/s; 0: no limit).
    current_rate_a_per_s: float = 0.0
    #: Current loop bandwidth 0x2F20 (Hz; 0: ideal).
    current_loop_bandwidth_hz: float = 0.0

    @classmethod
    def from_objects(cls, get: Any) -> StageRating:
        """The rating held by the objects, read with ``get(index)``."""
        rated_a = int(get(0x6075)) / 1000.0
        kt = int(get(0x6076)) / 1000.0 / rated_a
        peak = min(int(get(0x2110)) / 100.0, int(get(0x6073)) * rated_a / 1000.0)
        return cls(
            torque_constant_nm_per_a=kt,
            peak_current_a=peak,
            continuous_current_a=int(get(0x2111)) / 100.0,
            peak_time_s=int(get(0x2112)) / 1000.0,
            current_rate_a_per_s=int(get(0x2113)) / 1000.0,
            current_loop_bandwidth_hz=float(int(get(0x2F20))),
        )

    @property
    def i2t_limit_a2s(self) -> float:
        """``(Ip² - Ic²) tp`` (A² s); 0 when the continuous limit is not below the peak (no foldback)."""
        ip, ic = self.peak_current_a, self.continuous_current_a
        return (ip * ip - ic * ic) * self.peak_time_s if ip > ic else 0.0


class PowerStage:
    """The current path of one drive, advanced once per SYNC (pure: no clock, no I/O).

    :param rating: the limits (:class:`StageRating`).
    """

    def __init__(self, rating: StageRating) -> None:
        self.configure(rating)
        #: Torque delivered over the current period (Nm).
        self.torque_nm = 0.0
        #: The accumulated I²t above the continuous limit (A² s), and the most it has held.
        self.i2t_a2s = 0.0
        self.i2t_peak_a2s = 0.0
        #: The current limit acted on the last step (peak, foldback or rate).
        self.limited = False
        #: The I²t foldback reduced the current on the last step.
        self.folded = False
        self._reference_nm = 0.0

    def configure(self, rating: StageRating) -> None:
        """New limits (a master wrote an object); the I²t sum and the current are kept."""
        self.rating = rating
        kt = rating.torque_constant_nm_per_a
        # what every SYNC needs, in torque units (the hot path reads plain attributes)
        self._inv_kt = 1.0 / kt
        self._peak_nm = rating.peak_current_a * kt
        self._cont_nm = rating.continuous_current_a * kt
        self._ic2 = rating.continuous_current_a**2
        self._limit_a2s = rating.i2t_limit_a2s
        self._rate_nm_per_s = rating.current_rate_a_per_s * kt
        self._two_pi_bw = 2.0 * math.pi * rating.current_loop_bandwidth_hz

    def reset(self) -> None:
        """The bridge is off: no current (the I²t sum keeps cooling while the drive is idle)."""
        self.torque_nm = 0.0
        self._reference_nm = 0.0
        self.limited = self.folded = False

    @property
    def current_a(self) -> float:
        """Current delivered over the current period (A)."""
        return self.torque_nm * self._inv_kt

    @property
    def i2t_used(self) -> float:
        """The I²t sum as a fraction of the limit (0 .. 1; 0 without foldback)."""
        limit = self._limit_a2s
        return min(1.0, self.i2t_a2s / limit) if limit > 0 else 0.0

    @property
    def i2t_peak(self) -> float:
        """The most of the I²t limit used so far (0 .. 1): below 1, the stage never folded back."""
        limit = self._limit_a2s
        return min(1.0, self.i2t_peak_a2s / limit) if limit > 0 else 0.0

    def cool(self, dt_s: float) -> None:
        """Advance the I²t sum by *dt_s* with the current of the period that ended (A² s)."""
        if dt_s > 0:
            i = self.torque_nm * self._inv_kt
            total = self.i2t_a2s + (i * i - self._ic2) * dt_s
            if total <= 0.0:
                self.i2t_a2s = 0.0
            else:
                self.i2t_a2s = total
                if total > self.i2t_peak_a2s:
                    self.i2t_peak_a2s = total

    def step(self, demand_nm: float, dt_s: float, clamp_nm: float) -> float:
        """One SYNC: account the period that ended (*dt_s*), then deliver *demand_nm* for the next.

        :param demand_nm: torque the drive is asked for (Nm), already within the torque clamp or not.
        :param dt_s: time since the last step (s; 0: nothing advances, e.g. a direct latch in a test).
        :param clamp_nm: the torque clamp (0x6072 and the rig's peak, Nm), applied first.
        :returns: the torque delivered until the next SYNC (Nm).
        """
        self.cool(dt_s)
        limit_nm = clamp_nm if clamp_nm <= self._peak_nm else self._peak_nm
        folded = False
        limit = self._limit_a2s
        if limit > 0 and self.i2t_a2s >= limit and self._cont_nm < limit_nm:
            limit_nm = self._cont_nm
            folded = True
        if demand_nm > limit_nm:
            target, limited = limit_nm, True
        elif demand_nm < -limit_nm:
            target, limited = -limit_nm, True
        else:
            target, limited = demand_nm, False
        self.folded = folded and limited
        rate = self._rate_nm_per_s
        if rate > 0 and dt_s > 0:
            most = rate * dt_s
            prev = self._reference_nm
            if target > prev + most:
                target, limited = prev + most, True
            elif target < prev - most:
                target, limited = prev - most, True
        self._reference_nm = target
        if self._two_pi_bw > 0 and dt_s > 0:
            alpha = 1.0 - math.exp(-self._two_pi_bw * dt_s)
            self.torque_nm += alpha * (target - self.torque_nm)
        else:
            self.torque_nm = target
        self.limited = limited
        return self.torque_nm


@dataclass(frozen=True)
class PowerParams:
    """The drives' power stages at power-on (table ``[rig.power]``): one value per drive node, in
    node order (the arm: joint 1, joint 2). An empty list keeps the plant's stock motor and
    amplifier (docs/drive.md, "The power stage"). The master may write the objects over SDO."""

    #: Torque per ampere at the joint (motor torque constant times the gear), stored as the motor
    #: rated current 0x6075 = 0x6076 / this.
    torque_constant_nm_per_a: tuple[float, ...] = ()
    #: Peak current limit 0x2110 (A).
    peak_current_a: tuple[float, ...] = ()
    #: Continuous current limit 0x2111 (A); above it the I²t foldback counts.
    continuous_current_a: tuple[float, ...] = ()
    #: Time at peak current limit 0x2112 (s): how long the peak current is delivered.
    peak_time_s: tuple[float, ...] = ()
    #: Current max rate of change 0x2113 (A/s; 0: no limit).
    current_rate_a_per_s: tuple[float, ...] = ()
    #: Current loop bandwidth 0x2F20 (Hz; 0: ideal, the current follows within a SYNC period).
    current_loop_bandwidth_hz: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        # (key, lowest, highest): the objects' ranges in these units (0x2110/0x2111 INTEGER16 in
        # 0.01 A, 0x2112 UNSIGNED16 in ms, 0x2113 INTEGER32 in mA/s, 0x2F20 UNSIGNED16 in Hz; the
        # torque constant keeps 0x6075 = 10 Nm / kt at 1 mA or more)
        ranges = (
            ("torque_constant_nm_per_a", 0.0, 10000.0, "> 0 and <= 10000"),
            ("peak_current_a", 0.0, 327.67, "> 0 and <= 327.67 (0x2110 counts 0.01 A in 16 bits)"),
            ("continuous_current_a", 0.0, 327.67, "> 0 and <= 327.67 (0x2111 counts 0.01 A in 16 bits)"),
            ("peak_time_s", 0.0, 65.535, "> 0 and <= 65.535 (0x2112 counts ms in 16 bits)"),
            ("current_rate_a_per_s", -1.0, 2147483.0, ">= 0 (0: off) and <= 2147483"),
            ("current_loop_bandwidth_hz", -1.0, 65535.0, ">= 0 (0: ideal) and <= 65535"),
        )
        for key, low, high, valid in ranges:
            values = getattr(self, key)
            ok = all((v >= 0 if low < 0 else v > low) and v <= high for v in values)
            require(ok, key, list(values), f"every value must be {valid}")


#: Stock stages per plant, per drive node: (torque constant Nm/A, peak A, continuous A, peak time s).
#: The SEA's drive and the arm's joint 2: a Maxon EC-4pole 30 (48 V, about 25.5 mNm/A) behind a
#: 100:1 harmonic drive (about 78 % efficient): 2 Nm/A at the joint, rated 5 A (10 Nm), on a Copley
#: Accelnet set to 12 A peak (24 Nm, above the 20 Nm clamp) for 1 s. The arm's joint 1: a motor of
#: about 80 mNm/A through 100:1 (8 Nm/A), 7.5 A continuous (60 Nm) and 18 A peak (144 Nm, above
#: the 120 Nm clamp) for 1 s, on a larger Accelnet.
STOCK: dict[str, tuple[tuple[float, float, float, float], ...]] = {
    "sea": ((2.0, 12.0, 5.0, 1.0),),
    "arm2": ((8.0, 18.0, 7.5, 1.0), (2.0, 12.0, 5.0, 1.0)),
}


def power_on_values(
    plant: str, position: int, params: PowerParams, peak_torque_nm: float = 0.0
) -> tuple[float, float, float, float, float, float]:
    """``(kt, peak, continuous, peak time, rate, bandwidth)`` of the drive at *position* (0-based)
    of *plant*: the stock stage, overridden by ``[rig.power]``. A plant without a stock entry (a
    plug-in) gets a stage that never limits below its torque clamp *peak_torque_nm*: 2 Nm/A, the
    continuous limit at the clamp (so no I²t ever counts) and the peak 20 % above it.
    """
    stock = STOCK.get(plant)
    if stock is not None and position < len(stock):
        kt, peak, cont, tp = stock[position]
    else:
        kt, tp = 2.0, 1.0
        clamp = peak_torque_nm if peak_torque_nm > 0 else STOCK["sea"][0][2] * kt
        cont = clamp / kt
        peak = 1.2 * cont

    def pick(values: tuple[float, ...], default: float) -> float:
        return float(values[position]) if values else default

    p = params
    return (
        pick(p.torque_constant_nm_per_a, kt),
        pick(p.peak_current_a, peak),
        pick(p.continuous_current_a, cont),
        pick(p.peak_time_s, tp),
        pick(p.current_rate_a_per_s, 0.0),
        pick(p.current_loop_bandwidth_hz, 0.0),
    )


def store_power_on(od: Any, values: tuple[float, float, float, float, float, float]) -> None:
    """Store a stage's power-on objects in *od* (a :class:`~canrig.rig_sim.od.DriveDictionary`)."""
    kt, peak, cont, tp, rate, bw = values
    rated_ma = max(1, round(int(od.get(0x6076)) / kt))
    od.set(0x6075, 0, rated_ma)
    od.set(0x6073, 0, min(0xFFFF, math.ceil(peak * 1e6 / rated_ma)))  # never below 0x2110
    od.set(0x2110, 0, round(peak * 100))
    od.set(0x2111, 0, round(cont * 100))
    od.set(0x2112, 0, round(tp * 1000))
    od.set(0x2113, 0, round(rate * 1000))
    od.set(0x2F20, 0, round(bw))
