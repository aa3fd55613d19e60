"""``pacing calibrate``: CdA and Crr from a recorded ride with power (`pacing.calibrate`)."""
from __future__ import annotations

from ..constants import DRIVETRAIN_EFFICIENCY
from .args import print_json


def register(sub) -> None:
    p = sub.add_parser("calibrate", help="fit CdA and Crr to a recorded ride with power (virtual elevation)")
    p.add_argument("ride", help="GPX, TCX or FIT ride with time stamps and power, optionally .gz")
    p.add_argument("--mass", type=float, required=True, metavar="KG", help="total mass of rider and bicycle [kg]")
    p.add_argument("--fit-mass", action="store_true",
                   help="fit the mass too (what is fitted is mass / power-meter scale; --mass is the start)")
    p.add_argument("--window", type=float, default=1000.0, metavar="METRES",
                   help="windows with their own elevation offset [m] (default 1000)")
    p.add_argument("--efficiency", type=float, default=DRIVETRAIN_EFFICIENCY,
                   help=f"drivetrain efficiency [-] (default {DRIVETRAIN_EFFICIENCY:g}; 1 for a hub meter)")
    p.add_argument("--temperature", type=float, metavar="DEG_C",
                   help="air temperature at the start [deg C], for the air density (default: the standard atmosphere's)")
    p.add_argument("--rho", type=float, metavar="KG_M3", help="a constant air density instead [kg/m^3]")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.set_defaults(func=cmd_calibrate)


def cmd_calibrate(args) -> int:
    from ..calibrate import fit_cda_crr
    from ..ride import read_ride

    ride = read_ride(args.ride)
    fit = fit_cda_crr(ride, args.mass, fit_mass=args.fit_mass, window_m=args.window, efficiency=args.efficiency,
                      temperature_c=args.temperature, rho_kg_m3=args.rho)
    if args.json:
        print_json({"ride": ride.attrs["name"], **fit.summary()})
    else:
        print(fit.to_text(ride.attrs["name"]))
    return 0
