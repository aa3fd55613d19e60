"""A `Calibration` for the terminal: the values, what the ride alone says, the checks and the warnings."""
from __future__ import annotations

import math

from .result import label


def _pm(value, se, fmt) -> str:
    return f"{value:{fmt}}" + ("" if not math.isfinite(se) else f" +- {se:{fmt}}")


def _alone(est, fmt) -> str:
    return f"ride alone {_pm(est.data_value, est.data_se, fmt)}"


def calibration_text(c) -> str:
    est = c.estimates
    lines = [f"ride        {c.ride.rsplit('/', 1)[-1]}"]
    cda, crr = est["cda_m2"], est["crr"]
    lines.append(f"CdA         {_pm(cda.value, cda.se, '.4f')} m^2   ({_alone(cda, '.4f')})")
    prior = "" if crr.prior_sd is None else f"; prior {crr.prior_mean:.4f} +- {crr.prior_sd:.4f}"
    lines.append(f"Crr         {_pm(crr.value, crr.se, '.5f')}   ({_alone(crr, '.5f')}{prior})")
    if "mass_kg" in est:
        m = est["mass_kg"]
        given = (f"given {c.mass_given_kg:g} kg, free" if m.prior_sd is None
                 else f"given {c.mass_given_kg:g} +- {m.prior_sd:.1f} kg")
        lines.append(f"mass        {_pm(m.value, m.se, '.1f')} kg: mass / power-meter scale ({given}; "
                     f"{_alone(m, '.1f')})")
    else:
        lines.append(f"mass        {c.mass_given_kg:.1f} kg (given, exact)")
    if c.wind_model != "none":
        east, north = est["wind_east_ms"], est["wind_north_ms"]
        se = math.hypot(east.se, north.se)
        lines.append(f"wind        {c.wind_speed_ms:.1f} +- {se:.1f} m/s from {c.wind_from_deg:.0f} deg ({c.wind_model}"
                     + ("" if c.wind_model != "sectors" else
                        ", sector headwinds " + " ".join(f"{h:+.1f}" for h in c.sector_headwinds_ms)) + ")")
    lines.append(f"drag        {_pm(c.drag_force_n, c.drag_force_se_n, '.1f')} N at {c.drag_speed_kmh:.0f} km/h "
                 "(air and rolling together: what the ride fixes best)")
    lines.append(f"residual    {c.rms_m:.3f} m RMS (virtual - recorded elevation), {c.n_samples} samples in "
                 f"{c.n_windows} of {c.windows_total} windows of {c.window_m:g} m (about {c.inflation:.0f} samples "
                 "make one independent)")
    left = ", ".join(f"{n} {reason}" for reason, n in c.steps_left_out.items())
    lines.append(f"steps       {c.steps_used} of {c.steps_total} used" + (f"; left out: {left}" if left else ""))
    lines.append(f"air         {c.rho_kg_m3:.3f} kg/m^3 (mean), drivetrain efficiency {c.efficiency:g}")
    if c.grip is not None:
        lines.append(f"cornering   grip {c.grip:.2f} from {c.grip_corners} turns (the replays corner at it; "
                     "pacing.cornering)")
    if math.isfinite(c.replay_error_pct):
        lines.append(f"replay      whole ride {c.replay_error_pct:+.1f} % (textbook rider "
                     f"{c.textbook_replay_error_pct:+.1f} %), in sample")
    for i, h in enumerate(c.holdout):
        head = "held out    " if i == 0 else " " * 12
        if h.message:
            lines.append(f"{head}fit km {h.fit_km[0]:.1f}-{h.fit_km[1]:.1f}: could not be fitted alone")
            continue
        lines.append(f"{head}fit km {h.fit_km[0]:.1f}-{h.fit_km[1]:.1f}, predict km {h.predict_km[0]:.1f}-"
                     f"{h.predict_km[1]:.1f}: {h.error_pct:+.1f} % (textbook rider {h.textbook_error_pct:+.1f} %; "
                     f"that half's CdA {h.cda_m2:.3f}, Crr {h.crr:.4f}"
                     + ("" if h.grip is None else f", grip {h.grip:.2f}") + ")")
    lines += [f"warning     {w}" for w in c.warnings] or ["warning     none"]
    lines += [f"note        {n}" for n in c.notes]
    return "\n".join(lines)


__all__ = ["calibration_text", "label"]
