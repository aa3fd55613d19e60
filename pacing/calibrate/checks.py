"""Where a calibration cannot be trusted as it stands, in words; and its held-out check.

Every warning names what the ride could not tell apart and what it did
determine instead, so that no value is shown with a tight +- that the
ride does not support:

* **confounded unknowns**: two estimates from the ride alone correlate
  beyond `max_correlation` (jackknife over the windows) *and* leave one of
  them undetermined: its spread from the ride alone exceeds `PRECISION`,
  what a plan needs.  (A high correlation alone is the rule, not a defect:
  both drag terms grow with speed; on a clean ride with enough speed
  variation the two are determined all the same.)  CdA against Crr
  (a ride at one speed fixes only their sum, the drag at that speed, which
  is then given); Crr against the mass / power scale (on climbs); the wind
  against either (too few headings);
* **mass against power scale**: always exactly confounded (only ``eta k /
  m`` enters the balance); a warning when the ride alone needs a ratio
  more than 2 standard deviations from the given mass;
* **a prior that decides**: the ride alone determines an unknown less
  well than its prior does (its jackknife spread is the larger), so the
  value shown rests on the prior;
* **ride against prior**: the ride alone puts Crr more than 2.5 combined
  standard deviations from its prior (something in the ride acts as rolling
  resistance);
* **Crr outside 0.002-0.010**, the range of road tyres on asphalt, with the
  reasons found above;
* **a value at its bound**;
* **the held-out check**: either half predicted more than `HOLDOUT_LIMIT_PCT`
  off, and halves whose CdA or Crr differ by more than 3 standard errors.
"""
from __future__ import annotations

import math

import numpy as np

from .result import TEXTBOOK_CDA_M2, TEXTBOOK_CRR, HoldOut, label

#: The range of Crr for road tyres on asphalt [-].
ROAD_CRR = (0.002, 0.010)
#: A held-out error beyond this [%] is a warning.
HOLDOUT_LIMIT_PCT = 5.0
#: Standard deviations between the ride alone and a prior that count as a disagreement.
TENSION_SD = 2.5
#: The spread from the ride alone above which an unknown is not determined: 0.02 m^2 of CdA or 0.001 of Crr
#: is about 1 % of a flat time trial's time (the two make 70-90 % and 10-30 % of its resistance), 3 kg of
#: mass is 1 % on a climb.
PRECISION = {"cda_m2": 0.02, "crr": 0.001, "mass_kg": 3.0}


def warnings_of(outcome, estimates, options, mass_kg, drag, holdout) -> list[str]:
    """The warnings of a fit (module doc)."""
    out = []
    out += _bounds(outcome)
    confounded = _confounding(outcome, options, drag, mass_kg)
    out += confounded
    out += _mass_scale(estimates, options, mass_kg)
    out += _priors_decide(estimates, outcome)
    tension = _crr_tension(estimates)
    out += tension
    out += _crr_range(estimates, confounded, tension)
    out += _holdout(holdout, estimates)
    return out


def _bounds(outcome) -> list[str]:
    p, x = outcome.problem, outcome.x
    out = []
    for value, lo, hi, name in zip(x, p.lower, p.upper, p.names):
        if min(value - lo, hi - value) <= 1e-4 * (hi - lo):
            out.append(f"{label(name)} = {value:.6g} is at its bound [{lo:g}, {hi:g}]: not determined by this ride")
    return out


def _wind_names(outcome):
    return [n for n in outcome.names if n.startswith("wind_")]


def _undetermined(outcome, name) -> bool:
    se = outcome.se(name, data=True)
    return not math.isfinite(se) or se > PRECISION.get(name, 0.0)


def _confounding(outcome, options, drag, mass_kg) -> list[str]:
    limit = options.max_correlation
    names = outcome.names
    out = []

    def confounded(a, b):
        r = outcome.correlation(a, b)
        return (not math.isfinite(r) or abs(r) >= limit) and (_undetermined(outcome, a) or _undetermined(outcome, b))

    def spread(name, fmt):
        se = outcome.se(name, data=True)
        return f"+- {se:{fmt}}" if math.isfinite(se) else "not at all"

    if confounded("cda_m2", "crr"):
        r = outcome.correlation("cda_m2", "crr")
        speed, force, se = drag
        rest = ("their values rest on the Crr prior" if options.crr_prior_mean_sd() else
                "give a Crr prior (--crr-prior) or ride at more different speeds")
        out.append(f"CdA and Crr are confounded on this ride (r = {r:+.2f}; alone it fixes CdA {spread('cda_m2', '.3f')}"
                   f", Crr {spread('crr', '.4f')}): it determines the drag at {speed:.0f} km/h, {force:.1f} +- "
                   f"{se:.1f} N, not the two apart; {rest}")
    if "mass_kg" in names:
        if confounded("crr", "mass_kg"):
            i, j = names.index("crr"), names.index("mass_kg")
            slope = outcome.cov_data[i, j] / outcome.cov_data[j, j] if outcome.cov_data[j, j] > 0 else float("nan")
            out.append(f"Crr and the mass / power scale are confounded (r = {outcome.correlation('crr', 'mass_kg'):+.2f}"
                       f"; alone the ride fixes the mass {spread('mass_kg', '.1f')} kg): each kg moves Crr by "
                       f"{slope:+.2g}, so Crr is only as good as the mass")
        if confounded("cda_m2", "mass_kg"):
            out.append(f"CdA and the mass / power scale are confounded (r = "
                       f"{outcome.correlation('cda_m2', 'mass_kg'):+.2f}): CdA scales with the mass the fit settles on")
    for physical in ("cda_m2", "crr"):
        winds = [w for w in _wind_names(outcome) if confounded(physical, w)]
        if winds:
            worst = max(abs(outcome.correlation(physical, w)) for w in winds)
            out.append(f"the wind is confounded with {label(physical)} (|r| = {worst:.2f} from the ride alone): the "
                       "ride holds too few headings to tell them apart (laps or an out-and-back do)")
    return out


def _mass_scale(estimates, options, mass_kg) -> list[str]:
    est = estimates.get("mass_kg")
    if est is None:
        return []
    if est.prior_sd is None:
        return [f"mass and power-meter scale cannot be told apart: what is fitted is mass / (efficiency x scale) "
                f"= {est.value:.1f} +- {est.se:.1f} kg (given {mass_kg:g} kg)"]
    spread = math.hypot(est.data_se, est.prior_sd) if math.isfinite(est.data_se) else est.prior_sd
    z = (est.data_value - mass_kg) / spread
    if abs(z) <= 2:
        return []
    pct = 100.0 * (est.data_value / mass_kg - 1.0)
    return [f"mass against power scale: the ride alone needs mass / (efficiency x scale) = {est.data_value:.1f} +- "
            f"{est.data_se:.1f} kg where {mass_kg:g} +- {est.prior_sd:.1f} kg was given: the power meter reads "
            f"{abs(pct):.0f} % {'high' if pct > 0 else 'low'}, or rider and bicycle weigh {est.data_value:.0f} kg "
            f"(a ride cannot tell which); the fit settles at {est.value:.1f} kg, which turns this meter's watts "
            "into this ride's speeds"]


def _priors_decide(estimates, outcome) -> list[str]:
    """Unknowns the ride alone determines less well than their prior: the value rests on the prior."""
    out = []
    for name in ("crr", "mass_kg"):
        est = estimates.get(name)
        if est is None or est.prior_sd is None:
            continue
        if not math.isfinite(est.data_se) or est.data_se > est.prior_sd:
            alone = f"+- {est.data_se:.2g}" if math.isfinite(est.data_se) else "not at all"
            out.append(f"{label(name)} rests on the priors: the ride alone determines it {alone}, less well than its "
                       f"prior ({est.prior_mean:.4g} +- {est.prior_sd:.2g}); the fit gives {est.value:.4g} +- "
                       f"{est.se:.2g}, with the other unknowns' priors")
    if "wind_east_ms" in estimates:
        east, north = estimates["wind_east_ms"], estimates["wind_north_ms"]
        spread = max(east.data_se, north.data_se)
        if not math.isfinite(spread) or spread > east.prior_sd:
            out.append(f"the wind rests on its prior (calm +- {east.prior_sd:g} m/s): the ride alone determines it "
                       f"only to +- {spread:.1f} m/s")
    return out


def _crr_tension(estimates) -> list[str]:
    est = estimates["crr"]
    if est.prior_sd is None or not math.isfinite(est.data_se):
        return []
    z = (est.data_value - est.prior_mean) / math.hypot(est.data_se, est.prior_sd)
    if abs(z) <= TENSION_SD:
        return []
    return [f"the ride alone gives Crr = {est.data_value:.4f} +- {est.data_se:.4f} against the prior "
            f"{est.prior_mean:.4f} +- {est.prior_sd:.4f} ({z:+.1f} standard deviations): something in this ride "
            f"acts as {'more' if z > 0 else 'less'} rolling resistance (rough roads, a power meter's offset, braking "
            "while pedalling, drafting, a wrong mass); the fit settles at "
            f"{est.value:.4f}"]


def _crr_range(estimates, confounded, tension) -> list[str]:
    crr = estimates["crr"].value
    lo, hi = ROAD_CRR
    if lo <= crr <= hi:
        return []
    why = [w.split(":")[0] for w in confounded + tension]
    reason = ("; ".join(why)) if why else ("the ride determines Crr, but what it calls rolling resistance is more "
                                          "than the tyres: rough roads, braking, a power meter's offset")
    return [f"Crr = {crr:.4f} is outside {lo:g}-{hi:g}, the range of road tyres on asphalt, because: {reason}"]


def _holdout(holdout, estimates) -> list[str]:
    out = []
    for h in holdout:
        if h.message:
            out.append(f"held out: km {h.fit_km[0]:.1f}-{h.fit_km[1]:.1f} could not be fitted alone ({h.message})")
        elif abs(h.error_pct) > HOLDOUT_LIMIT_PCT:
            out.append(f"held out: fitted on km {h.fit_km[0]:.1f}-{h.fit_km[1]:.1f}, km {h.predict_km[0]:.1f}-"
                       f"{h.predict_km[1]:.1f} is predicted {h.error_pct:+.1f} % "
                       f"({'too fast' if h.error_pct < 0 else 'too slow'}; the textbook rider "
                       f"{h.textbook_error_pct:+.1f} %)")
    fitted = [h for h in holdout if not h.message]
    if len(fitted) == 2:
        for name in ("cda_m2", "crr"):
            est = estimates[name]
            a, b = getattr(fitted[0], name), getattr(fitted[1], name)
            se = 2.0 * est.data_se  # each half holds half the windows: sqrt(2) x the whole ride's, twice
            if math.isfinite(se) and se > 0 and abs(a - b) > 3 * se:
                out.append(f"the halves disagree on {label(name)}: {a:.4g} (first) against {b:.4g} (second), more "
                           "than 3 standard errors apart: wind, position or road changed along the ride")
    return out


# -- the held-out check --------------------------------------------------------------------
def holdout_check(ride, steps, mass_kg, options, wind, outcome, build) -> tuple[HoldOut, ...]:
    """Fit each half of the ride alone (with the whole ride's data weight) and replay the other.

    `build(outcome_of_half, span_m)` turns a half's fit into a
    `Calibration`-like object with ``rider()``, ``model()`` and
    ``wind_for`` (its cornering grip read off the same half).
    """
    from ..errors import InputError
    from .fit import fit_steps

    length = float(steps.path_m[-1])
    halves = [(0.0, length / 2), (length / 2, length)]
    out = []
    for fit_span, predict_span in (halves, halves[::-1]):
        km = lambda span: (span[0] / 1000.0, span[1] / 1000.0)  # noqa: E731
        textbook = _replay_error(ride, _textbook(mass_kg, options), _physics(options), None, predict_span)
        try:
            half = build(fit_steps(steps.restrict(*fit_span), mass_kg, options, wind, weight=outcome.weight,
                                   jackknife=False), fit_span)
        except InputError as exc:
            out.append(HoldOut(km(fit_span), km(predict_span), float("nan"), textbook, message=str(exc)))
            continue
        error = _replay_error(ride, half.rider(), half.model(), half.wind_for if half.wind_model == "sectors"
                              else None, predict_span)
        out.append(HoldOut(km(fit_span), km(predict_span), error, textbook, cda_m2=half.cda_m2, crr=half.crr,
                           mass_kg=half.mass_kg, wind_speed_ms=half.wind_speed_ms, grip=half.grip))
    return tuple(out)


def _physics(options):
    from ..model import Model

    return Model.realistic(efficiency=options.efficiency, wheel_inertia_kg=options.wheel_inertia_kg,
                           temperature_c=options.temperature_c,
                           air_density="constant" if options.rho_kg_m3 is not None else "altitude")


def _textbook(mass_kg, options):
    from ..rider import Rider

    return Rider(mass_kg=mass_kg, cda_m2=TEXTBOOK_CDA_M2, crr=TEXTBOOK_CRR, name="textbook",
                 rho_kg_m3=options.rho_kg_m3 or 1.2)


def _replay_error(ride, rider, model, wind, span) -> float:
    from ..errors import InputError
    from ..replay import replay

    try:
        return replay(ride, rider, model, wind=wind, span_m=span).error_pct
    except InputError:
        return float("nan")


def replay_errors(ride, calibration, mass_kg, options) -> tuple[float, float]:
    """The whole ride replayed with the fit, and with the textbook rider [%] (in-sample)."""
    wind = calibration.wind_for if calibration.wind_model == "sectors" else None
    fitted = _replay_error(ride, calibration.rider(), calibration.model(), wind, None)
    return fitted, _replay_error(ride, _textbook(mass_kg, options), _physics(options), None, None)


def drag_at_median_speed(outcome, steps, mass_kg) -> tuple[float, float, float]:
    """The resistive force at the median speed of the steps used, and its jackknife spread [km/h, N, N]."""
    used = steps.good & (steps.v > 0)
    v = float(np.median(steps.v[used]))
    rho = float(np.mean(steps.rho[used]))
    p = outcome.problem

    def force(x):
        return 0.5 * rho * x[0] * v * v + x[1] * p.mass(x) * p.g

    reps = outcome.replicates_data
    if reps is None:
        return 3.6 * v, force(outcome.x), float("nan")
    vals = np.array([force(r) for r in reps])
    k = len(vals)
    return 3.6 * v, force(outcome.x), float(np.sqrt((k - 1) / k * np.sum((vals - vals.mean()) ** 2)))
