"""``pacing calibrate``: CdA and Crr from a recorded ride with power (`pacing.calibrate`)."""
from __future__ import annotations

from ..errors import InputError
from .args import add_options, print_json, read_options


def register(sub) -> None:
    from ..calibrate import CalibrationOptions

    p = sub.add_parser("calibrate", help="fit CdA and Crr to a recorded ride with power (virtual elevation)")
    p.add_argument("ride", help="GPX, TCX or FIT ride with time stamps and power, optionally .gz")
    add_options(p, CalibrationOptions, group_name="calibrate")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.set_defaults(func=cmd_calibrate)


def cmd_calibrate(args) -> int:
    from ..calibrate import CalibrationOptions, fit_cda_crr
    from ..ride import read_ride

    opts = CalibrationOptions(**read_options(args, CalibrationOptions, group_name="calibrate"))
    if opts.mass_kg is None:
        raise InputError("--mass is required: the total mass of rider and bicycle [kg]")
    ride = read_ride(args.ride)
    fit = fit_cda_crr(ride, opts.mass_kg, fit_mass=opts.fit_mass, window_m=opts.window_m,
                      efficiency=opts.efficiency, temperature_c=opts.temperature_c, rho_kg_m3=opts.rho_kg_m3)
    if args.json:
        print_json({"ride": ride.attrs["name"], **fit.summary()})
    else:
        print(fit.to_text(ride.attrs["name"]))
    return 0
