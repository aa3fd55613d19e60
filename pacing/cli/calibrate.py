"""``pacing calibrate``: CdA, Crr, mass / power scale and wind from a recorded ride with power.

Every flag but ``--mass`` and the output flags is a field of
`pacing.calibrate.CalibrationOptions`.
"""
from __future__ import annotations

from pathlib import Path

from ..calibrate import CalibrationOptions
from .args import add_options, flag_of, print_json, read_options


def register(sub) -> None:
    p = sub.add_parser("calibrate", help="fit CdA, Crr, mass / power scale and wind to a recorded ride with power "
                                         "(virtual elevation), with its held-out check")
    p.add_argument("ride", help="GPX, TCX or FIT ride with time stamps and power, optionally .gz")
    p.add_argument("--mass", type=float, required=True, metavar="KG", help="total mass of rider and bicycle [kg]")
    add_options(p.add_argument_group("calibration (pacing.calibrate.CalibrationOptions)"), CalibrationOptions,
                group_name="calibrate")
    p.add_argument("--rider", default="amateur-75kg-cp250",
                   help="with --out: the rider (preset or TOML) whose fatigue fields the written rider keeps "
                        "(default: amateur-75kg-cp250)")
    p.add_argument("--name", help="with --out: the written rider's name (default: calibrated-<ride>)")
    p.add_argument("--out", type=Path, help="folder for rider.toml (the calibrated rider) and calibration.json")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.set_defaults(func=cmd_calibrate)


def cmd_calibrate(args) -> int:
    from ..calibrate import CalibrationOptions, fit_cda_crr
    from ..ride import read_ride

    options = CalibrationOptions(**read_options(args, CalibrationOptions, group_name="calibrate"))
    ride = read_ride(args.ride)
    fit = fit_cda_crr(ride, args.mass, options)
    written = write_calibration(fit, args, options) if args.out else []
    if args.json:
        print_json({"ride_file": ride.attrs["name"], **fit.summary(), "written": [str(p) for p in written]})
    else:
        print(fit.to_text())
        if written:
            print(f"wrote {', '.join(p.name for p in written)} to {args.out}/")
    return 0


def write_calibration(fit, args, options) -> list[Path]:
    """rider.toml (the fit on the fatigue fields of --rider) and calibration.json into --out, atomically."""
    import json
    import shlex

    from ..output import plain, write_text_atomic
    from ..rider import resolve_rider

    base = resolve_rider(args.rider)
    rider = fit.rider(base, name=args.name)
    rider = rider.replace(mass_kg=round(rider.mass_kg, 2), cda_m2=round(rider.cda_m2, 4), crr=round(rider.crr, 5))
    est = fit.estimates
    specs = CalibrationOptions.specs()
    flags = []
    for key, value in options.changed().items():
        flag = flag_of(key, specs[key])
        flags.append(flag if value is True else f"--no-{flag[2:]}" if value is False else f"{flag} {value:g}"
                     if isinstance(value, float) else f"{flag} {value}")
    command = " ".join(["pacing calibrate", shlex.quote(str(args.ride)), "--mass", f"{args.mass:g}", *flags])
    wind = (f"; wind {fit.wind_speed_ms:.1f} m/s from {fit.wind_from_deg:.0f} deg (replay with --wind "
            f"{fit.wind_speed_ms:.1f}@{fit.wind_from_deg:.0f})" if fit.wind_model != "none" else "")
    if fit.grip is not None:
        wind += (f"; cornering grip {fit.grip:g} from {fit.grip_corners} turns (replay with --grip {fit.grip:g}; "
                 "a race on closed roads corners at the tyres' limit)")
    header = (f"A rider calibrated by virtual elevation (docs/model.md, \"Rider calibration\") from\n"
              f"{Path(str(args.ride)).name}: {command}\n"
              f"Fitted under drivetrain efficiency {fit.efficiency:g}, the wheels' {fit.wheel_inertia_kg:.2f} kg and "
              f"air density from altitude{wind}:\nsolve or replay with --model realistic.  The fatigue fields are "
              f"those of {base.name}.  Warnings of the fit:\n"
              + ("\n".join(f"- {w}" for w in fit.warnings) or "- none"))
    comments = {"mass_kg": f"fitted mass / power-meter scale, +- {fit.mass_se_kg:.1f} (given {fit.mass_given_kg:g})"
                if "mass_kg" in est else "given",
                "cda_m2": f"fitted, +- {fit.cda_se_m2:.3f}", "crr": f"fitted, +- {fit.crr_se:.4f}"}
    return [write_text_atomic(args.out / "rider.toml", rider.to_toml(header, comments)),
            write_text_atomic(args.out / "calibration.json", json.dumps(fit.summary(), indent=2, default=plain))]
