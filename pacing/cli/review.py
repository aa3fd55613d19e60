"""``pacing review``: a recorded ride against its plan, section by section (`pacing.review`).

Writes ``review.csv`` (one row per plan section), ``review.json`` and the
figure ``review.png`` into ``--out``, each file atomically.
"""
from __future__ import annotations

from pathlib import Path

from ..review import ReviewOptions
from .args import add_options, print_json, read_options


def register(sub) -> None:
    p = sub.add_parser("review", help="a recorded ride against its plan: where was time gained or lost?")
    p.add_argument("ride", help="GPX, TCX or FIT ride with time stamps and power, optionally .gz")
    p.add_argument("--plan", type=Path, required=True, metavar="DIR",
                   help="folder of `pacing solve COURSE --out DIR` (its plan.csv and summary.json)")
    p.add_argument("--rider", help="the plan's rider, preset or TOML (default: the rider its summary.json names, "
                                   "if that is a preset)")
    add_options(p.add_argument_group("review (pacing.review.ReviewOptions)"), ReviewOptions, group_name="review")
    p.add_argument("--out", type=Path, help="folder for review.csv, review.json and review.png")
    p.add_argument("--svg", action="store_true", help="with --out, the figure as SVG too")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.set_defaults(func=cmd_review)


def cmd_review(args) -> int:
    import json

    from ..errors import InputError
    from ..output import plain, write_text_atomic
    from ..plots import plot_review, save_figure
    from ..review import read_plan, review
    from ..ride import read_ride
    from ..rider import PRESETS, resolve_rider

    if args.svg and not args.out:
        raise InputError("--svg needs --out DIR")
    plan, summary = read_plan(args.plan)
    name = summary.get("rider")
    if args.rider is None and name not in PRESETS:
        raise InputError(f"{args.plan}: the plan's rider {name!r} is not a preset; give it with --rider FILE.toml")
    rider = resolve_rider(args.rider or name)
    options = ReviewOptions(**read_options(args, ReviewOptions, group_name="review"))
    result = review(read_ride(args.ride), plan, rider, options, plan_name=str(args.plan),
                    model_name=summary.get("model", "report"))
    written = []
    if args.out:
        written = [write_text_atomic(args.out / "review.csv", result.table.to_csv(index=False, float_format="%.6g")),
                   write_text_atomic(args.out / "review.json", json.dumps(result.summary(), indent=2, default=plain))]
        written += save_figure(plot_review(result), args.out / "review.png", svg=args.svg)
    if args.json:
        print_json({**result.summary(), "written": [str(p) for p in written]})
    else:
        print(result.to_text())
        if written:
            print(f"wrote {', '.join(p.name for p in written)} to {args.out}/")
    return 0
