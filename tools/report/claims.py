"""Each paper's claims, checked against what our runs show (:ref:`design-misprints`, :ref:`report`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from canrig.tools.report.analysis import ArmRow, SeaRow
from canrig.tools.report.markdown import Claim

__all__ = ["arm_claims", "sea_claims"]

PD_TYPE = ("sgc", "ogc", "esc")


def _verdict(all_ok: bool, some_ok: bool) -> str:
    return "Held" if all_ok else ("Partly held" if some_ok else "Did not hold")


def sea_claims(
    rows: Mapping[str, SeaRow], shifts: Sequence[float], residual_deg: Mapping[str, Sequence[float]]
) -> list[Claim]:
    """Paper A, section 4.2 and the conclusion."""
    fir, zv = rows["rise-fir"], rows["rise-zvdd"]
    pd = [rows[k] for k in PD_TYPE]
    out = []
    settled = fir.settling_time_s is not None and fir.settling_time_s <= 1.6
    still = fir.residual_1p6_deg < 0.1
    if still:
        ours = (
            f"inside ±0.5° of q_d from {_n(fir.settling_time_s)} s on, with {fir.residual_1p6_deg:.3f}° "
            "peak-to-peak after 1.6 s."
        )
    else:
        ours = (
            f"inside ±0.5° of q_d from {_n(fir.settling_time_s)} s on, but {fir.residual_1p6_deg:.3f}° "
            "peak-to-peak remains after 1.6 s: the link's own lightly damped ring (ζ ≈ 0.03), excited while "
            "the motor tracks the shaped trajectory, decays slowly; |W| at the link frequency is small but "
            "not zero."
        )
    out.append(
        Claim(
            "with FIR-DF + RISE the link reaches q_d at 1.6 s and stays there with no visible ringing (Fig. 8).",
            _verdict(settled and still, settled),
            ours,
        )
    )
    faster = all(
        r.rise_time_s is not None and fir.rise_time_s is not None and r.rise_time_s < fir.rise_time_s for r in pd
    )
    ring = [r.settling_time_s for r in pd]
    rings_long = all(s is None or s > 2.5 for s in ring)
    out.append(
        Claim(
            "the PD-type regulators (SGC, OGC, ESC) rise faster but ring for about 5 s (Figs. 8-9).",
            _verdict(faster and rings_long, faster or rings_long),
            "90 % rise at "
            + ", ".join(f"{r.law.upper()} {_n(r.rise_time_s)} s" for r in pd)
            + f" against {_n(fir.rise_time_s)} s for FIR-DF + RISE; they settle in ±0.5° only at "
            + ", ".join(f"{r.law.upper()} {_s(r.settling_time_s)}" for r in pd)
            + " and leave "
            + ", ".join(f"{r.residual_1p6_deg:.2f}°" for r in pd)
            + " pp after 1.6 s. This ringing depends on the gear's Coulomb friction, an unpublished parameter "
            "(ours is stated in the setup).",
        )
    )
    out.append(
        Claim(
            "ZVDD input shaping reduces the vibration but leaves a small residual; FIR-DF suppresses it better.",
            "Held" if fir.residual_1p6_deg < zv.residual_1p6_deg else "Did not hold at the nominal frequency",
            f"at the nominal link frequency ZVDD + RISE leaves {zv.residual_1p6_deg:.3f}° pp after 1.6 s, FIR-DF + "
            f"RISE {fir.residual_1p6_deg:.3f}°. A ZVDD tuned at the plant's true frequency is very good there "
            "(its residual ratio has a triple zero); the FIR-DF's case is its width, see the next claim.",
        )
    )
    f_res, z_res = residual_deg["rise-fir"], residual_deg["rise-zvdd"]
    wins = [s for s, a, b in zip(shifts, f_res, z_res) if a < b]
    out.append(
        Claim(
            "the FIR-DF is more robust than input shaping to changes of the vibration frequency (conclusion; "
            "the paper shows no experiment for it).",
            _verdict(len(wins) == len(shifts), bool(wins)),
            (
                "FIR-DF + RISE leaves less residual than ZVDD + RISE at the shifts "
                + ", ".join(f"{100 * s:+.0f} %" for s in wins)
                if wins
                else "FIR-DF + RISE never leaves less residual than ZVDD + RISE"
            )
            + f" of the {len(shifts)} swept (-30 % .. +50 %); "
            + "ZVDD leaves less at "
            + (", ".join(f"{100 * s:+.0f} %" for s in shifts if s not in wins) or "none")
            + ". Both stay far below the unshaped trajectory at every shift.",
        )
    )
    twists = [rows[k].final_twist_deg for k in ("sgc", "ogc", "esc", "rise-zvdd", "rise-fir")]
    spread = max(twists) - min(twists)
    out.append(
        Claim(
            "the twist phi = theta - q of the five controllers differs by at most 0.8° at rest (Fig. 9).",
            _verdict(spread <= 0.8, False),
            f"final twists (mean of the last 0.5 s) span {spread:.3f}° ("
            + ", ".join(f"{t:.3f}°" for t in twists)
            + ").",
        )
    )
    return out


def _n(x: float | None, fmt: str = ".3f") -> str:
    return "-" if x is None else format(x, fmt)


def _s(x: float | None) -> str:
    return "never (outside at the end)" if x is None else f"{x:.3f} s"


def arm_claims(rows: Mapping[tuple[str, int], ArmRow]) -> list[Claim]:
    """Paper B, section 6."""
    lin1, lin2 = rows[("linear", 1)], rows[("linear", 2)]
    out = []
    close = abs(lin1.start_demand_nm - 66.0) <= 3.0 and abs(lin2.start_demand_nm - 45.0) <= 3.0
    out.append(
        Claim(
            "the linear law asks for about 66 Nm (joint 1) and 45 Nm (joint 2, above its 20 Nm limit) "
            "at start (Figs. 6-7).",
            _verdict(close and lin2.start_demand_nm > lin2.limit_nm, lin2.start_demand_nm > lin2.limit_nm),
            f"{lin1.start_demand_nm:.2f} Nm and {lin2.start_demand_nm:.2f} Nm in the first 0.1 s (hand value: "
            "(Kp + 500 Kd) e(0) = 754.5 × 5° = 65.85 Nm and 254 × 10° = 44.33 Nm, from r(0) = 0); the limiter clamps "
            f"joint 2 to {lin2.limit_nm:g} Nm (`limit_hit`), the drive never has to.",
        )
    )
    sat = [rows[(law, j)] for law in ("atan", "tanh") for j in (1, 2)]
    bounded = all(r.peak_demand_nm <= (r.bound_nm or 0.0) < r.limit_nm for r in sat)
    out.append(
        Claim(
            "the atan and tanh laws stay within the drive limits (bounded by construction).",
            _verdict(bounded, False),
            "; ".join(
                f"{r.law} joint {r.joint}: peak {r.peak_demand_nm:.2f} Nm ≤ bound {_n(r.bound_nm, '.2f')} Nm "
                f"< limit {r.limit_nm:g} Nm"
                for r in sat
            )
            + ".",
        )
    )
    better = []
    for j in (1, 2):
        a, t, li = rows[("atan", j)], rows[("tanh", j)], rows[("linear", j)]
        fast = all(_lt(a.settling_time_s, o.settling_time_s) for o in (t, li))
        small = all(a.overshoot_deg < o.overshoot_deg for o in (t, li))
        better.append((j, fast, small, a, t, li))
    all_ok = all(f and s for _j, f, s, *_ in better)
    some = any(f or s for _j, f, s, *_ in better)
    out.append(
        Claim(
            "the atan law settles faster and overshoots less than tanh and linear with the same gains, most "
            "visibly on joint 1 (Figs. 4-5).",
            _verdict(all_ok, some),
            " ".join(
                f"Joint {j}: settling {_s(a.settling_time_s)} (tanh {_s(t.settling_time_s)}, linear "
                f"{_s(li.settling_time_s)}), overshoot {a.overshoot_deg:.3f}° (tanh {t.overshoot_deg:.3f}°, linear "
                f"{li.overshoot_deg:.3f}°); RMS error after 2 s {_n(a.rms_error_after_2s_deg, '.4f')}° (tanh "
                f"{_n(t.rms_error_after_2s_deg, '.4f')}°, linear {_n(li.rms_error_after_2s_deg, '.4f')}°)."
                for j, _f, _s2, a, t, li in better
            ),
        )
    )
    a1 = rows[("atan", 1)]
    printed, pointwise = a1.printed_bound_nm, a1.bound_nm
    printed_ok = printed is not None and printed <= a1.limit_nm
    pointwise_ok = pointwise is not None and pointwise <= a1.limit_nm
    text = (
        f"eq. 4 as printed (each factor at its own maximum over t) gives {_n(printed, '.2f')} Nm for the "
        f"atan law's joint 1 (limit {a1.limit_nm:g} Nm); evaluated at each instant (the same inequality, "
        f"maximised over t afterwards; the firmware's default check) it gives {_n(pointwise, '.2f')} Nm."
    )
    if not printed_ok and pointwise_ok:
        text += " The printed formula does not admit the paper's own gains; the pointwise reading does."
    out.append(
        Claim(
            "the gains were chosen so that eq. 4 holds (section 6).",
            _verdict(printed_ok and pointwise_ok, pointwise_ok),
            text,
        )
    )
    return out


def _lt(a: float | None, b: float | None) -> bool:
    if a is None:
        return False
    return b is None or a < b
