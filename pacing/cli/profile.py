"""``pacing profile``: CP, W' and Pm from the mean-maximal power of rides (`pacing.profile`).

Writes, into ``--out``: ``rider.toml`` (the three-parameter fit on the
``--rider`` it starts from), ``rider-wbal.toml`` (W'bal's CP and W'),
``profile.json``, ``mmp.csv`` and the figure ``profile.png``; each file
atomically (`pacing.output`).
"""
from __future__ import annotations

from pathlib import Path

from ..profile import ProfileOptions
from .args import add_options, print_json, read_options


def register(sub) -> None:
    p = sub.add_parser("profile", help="fit CP, W' and Pm (and W'bal's CP and W') to the mean-maximal power of rides")
    p.add_argument("rides", nargs="+", help="GPX, TCX or FIT rides with time stamps and power, optionally .gz")
    p.add_argument("--rider", default="amateur-75kg-cp250",
                   help="rider (preset or TOML) whose mass and drag the written rider keeps (default: "
                        "amateur-75kg-cp250)")
    p.add_argument("--name", help="name of the written rider (default: profile-<first ride>)")
    add_options(p.add_argument_group("profile (pacing.profile.ProfileOptions)"), ProfileOptions,
                group_name="profile")
    p.add_argument("--out", type=Path, help="folder for rider.toml, rider-wbal.toml, profile.json, mmp.csv and "
                                            "profile.png")
    p.add_argument("--svg", action="store_true", help="with --out, the figure as SVG too")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.set_defaults(func=cmd_profile)


def cmd_profile(args) -> int:
    from ..errors import InputError
    from ..profile import fit_profile
    from ..ride import read_ride
    from ..rider import resolve_rider

    if args.svg and not args.out:
        raise InputError("--svg needs --out DIR")
    base = resolve_rider(args.rider)
    options = ProfileOptions(**read_options(args, ProfileOptions, group_name="profile"))
    profile = fit_profile([read_ride(path) for path in args.rides], options)
    name = args.name or f"profile-{Path(args.rides[0]).name.split('.')[0]}"
    written = write_profile(profile, base, name, args.out, svg=args.svg) if args.out else []
    if args.json:
        print_json({**profile.summary(), "written": [str(p) for p in written]})
    else:
        print(profile.to_text())
        if written:
            print(f"wrote {', '.join(p.name for p in written)} to {args.out}/")
    return 0


def write_profile(profile, base, name, out: Path, *, svg: bool = False) -> list[Path]:
    """The profile's files into `out` (module doc)."""
    import json

    from ..output import plain, write_text_atomic
    from ..plots import plot_profile, save_figure

    f = profile.cp3
    rides = ", ".join(profile.rides)
    spread = lambda i, scale=1.0, unit="W": ("" if f.se[i] != f.se[i] else  # noqa: E731
                                            f"; {f.low[i] / scale:.0f}-{f.high[i] / scale:.0f} {unit} with one "
                                            "effort left out")
    header = (f"Rider profile fitted by `pacing profile` to the mean-maximal power of {rides}:\n"
              f"the lowest three-parameter critical-power curve above it (docs/model.md, \"Rider profile\").\n"
              f"Mass, drag and air are those of {base.name}; the fatigue fields are fitted.\n"
              "A profile from rides is a lower bound: efforts that were not all out lie below the curve.")
    rider = profile.rider(base, name=name)
    comments = {"cp_w": f"fitted P0{spread(0)}", "awc_j": f"fitted A{spread(1, 1.0, 'J')}",
                "pmax_w": f"fitted Pm{spread(2)}"}
    written = [write_text_atomic(out / "rider.toml", rider.to_toml(header, comments))]
    if profile.cp2 is not None:
        c = profile.cp2
        wbal = profile.rider(base, name=f"{name}-wbal", wbal=True)
        head = (header + f"\nThis file holds W'bal's CP and W' (two-parameter fit over {c.durations[0]}-"
                f"{c.durations[-1]} s):\nsolve with --fatigue wbal (or --model realistic) with it.")
        written.append(write_text_atomic(out / "rider-wbal.toml", wbal.to_toml(
            head, {"cp_w": "fitted W'bal CP", "awc_j": "fitted W'bal W'", "pmax_w": "Pm of the three-parameter fit"})))
    written.append(write_text_atomic(out / "profile.json", json.dumps(profile.summary(), indent=2, default=plain)))
    written.append(write_text_atomic(out / "mmp.csv", profile.mmp.to_csv(index=False, float_format="%.6g")))
    written += save_figure(plot_profile(profile), out / "profile.png", svg=svg)
    return written
