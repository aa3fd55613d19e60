"""``pacing calibrate``: CdA, Crr, mass / power scale and wind from a recorded ride with power.

Every flag but ``--mass`` and the output flags is a field of
`pacing.calibrate.CalibrationOptions`.
"""
from __future__ import annotations

from ..calibrate import CalibrationOptions
from .args import add_options, print_json, read_options


def register(sub) -> None:
    p = sub.add_parser("calibrate", help="fit CdA, Crr, mass / power scale and wind to a recorded ride with power "
                                         "(virtual elevation), with its held-out check")
    p.add_argument("ride", help="GPX, TCX or FIT ride with time stamps and power, optionally .gz")
    p.add_argument("--mass", type=float, required=True, metavar="KG", help="total mass of rider and bicycle [kg]")
    add_options(p.add_argument_group("calibration (pacing.calibrate.CalibrationOptions)"), CalibrationOptions,
                group_name="calibrate")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.set_defaults(func=cmd_calibrate)


def cmd_calibrate(args) -> int:
    from ..calibrate import fit_cda_crr
    from ..ride import read_ride

    options = CalibrationOptions(**read_options(args, CalibrationOptions, group_name="calibrate"))
    ride = read_ride(args.ride)
    fit = fit_cda_crr(ride, args.mass, options)
    if args.json:
        print_json({"ride_file": ride.attrs["name"], **fit.summary()})
    else:
        print(fit.to_text())
    return 0
