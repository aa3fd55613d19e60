"""``pacing replay``: predict a recorded ride from its own power and compare with the record (`pacing.replay`).

Prints the recorded and predicted time and speed per km, the total and the
error, what was cut (stops, pauses, gaps) and what the model could not
ride.  ``--out DIR`` writes ``segments.csv``, ``km.csv``, ``replay.json``
and the figure ``replay.png``, each atomically.
"""
from __future__ import annotations

from pathlib import Path

from ..cleaning import CourseOptions
from ..pieces import PieceOptions
from .args import add_model_args, add_options, load_model, print_json, read_options


def register(sub) -> None:
    p = sub.add_parser("replay", help="predict a recorded ride from its own power: per-km time and speed against "
                                      "the record")
    p.add_argument("ride", help="GPX, TCX or FIT ride with time stamps and power, optionally .gz")
    p.add_argument("--rider", default="amateur-75kg-cp250",
                   help="preset or rider TOML (default: amateur-75kg-cp250, the textbook rider: CdA 0.32, Crr 0.004)")
    add_model_args(p, default="realistic")
    add_options(p.add_argument_group("where the ride is cut (pacing.pieces.PieceOptions)"), PieceOptions,
                group_name="pieces")
    add_options(p.add_argument_group("the pieces' courses (as GPS courses; no dead band unless given)"),
                CourseOptions, group_name="course", show_defaults=False)
    p.add_argument("--out", type=Path, help="folder for segments.csv, km.csv, replay.json and replay.png")
    p.add_argument("--svg", action="store_true", help="with --out, the figure as SVG too")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.set_defaults(func=cmd_replay)


def cmd_replay(args) -> int:
    import json

    from ..errors import InputError
    from ..output import plain, write_text_atomic
    from ..plots import plot_replay, save_figure
    from ..replay import replay
    from ..ride import read_ride
    from ..rider import resolve_rider

    if args.svg and not args.out:
        raise InputError("--svg needs --out DIR")
    if getattr(args, "wind_csv", None):
        raise InputError("--wind-csv gives one wind per course segment; a replay's courses are its pieces: "
                         "give --wind SPEED@FROM")
    rider = resolve_rider(args.rider)
    model = load_model(args, None)
    pieces = PieceOptions(**read_options(args, PieceOptions, group_name="pieces"))
    course = CourseOptions(**read_options(args, CourseOptions, group_name="course"))
    result = replay(read_ride(args.ride), rider, model, options=pieces, course_options=course)
    written = []
    if args.out:
        written = [
            write_text_atomic(args.out / "segments.csv", result.segments.to_csv(index=False, float_format="%.6g")),
            write_text_atomic(args.out / "km.csv", result.km.to_csv(index=False, float_format="%.6g")),
            write_text_atomic(args.out / "replay.json", json.dumps(result.summary(), indent=2, default=plain)),
        ]
        written += save_figure(plot_replay(result), args.out / "replay.png", svg=args.svg)
    if args.json:
        print_json({**result.summary(), "written": [str(p) for p in written]})
    else:
        print(replay_text(result))
        if written:
            print(f"wrote {', '.join(p.name for p in written)} to {args.out}/")
    return 0


def replay_text(r) -> str:
    from ..result import hms

    lines = [f"ride        {r.name} ({r.pieces.length_m / 1000:.2f} km, {hms(r.pieces.duration_s)} elapsed)",
             f"rider       {r.rider}; model {r.model}",
             f"{'km':>4} {'recorded':>9} {'predicted':>9} {'rec km/h':>8} {'pred km/h':>9} {'error':>7} {'power':>6}"]
    for k in r.km.itertuples(index=False):
        lines.append(f"{k.km:>4} {_mmss(k.recorded_time_s):>9} {_mmss(k.predicted_time_s):>9} "
                     f"{k.recorded_speed_kmh:>8.1f} {k.predicted_speed_kmh:>9.1f} {k.error_pct:>+6.1f}% "
                     f"{k.power_w:>5.0f}W")
    s = r.summary()
    lines.append(f"total       recorded {hms(s['recorded_time_s'])} ({s['recorded_time_s']:.0f} s), predicted "
                 f"{hms(s['predicted_time_s'])} ({s['predicted_time_s']:.0f} s): {s['error_pct']:+.1f} % "
                 f"(negative: the model is too fast); per-km mean absolute error {s['km_mae_pct']:.1f} %")
    lines.append(f"compared    {s['compared_m'] / 1000:.2f} of {s['ride_length_m'] / 1000:.2f} km in "
                 f"{s['pieces']} moving piece(s), each started at its recorded speed")
    cuts = r.pieces.cuts
    if cuts:
        kinds = {}
        for c in cuts:
            kinds.setdefault(c.kind, []).append(c)
        what = {"stop": "stop", "gap": "gap (lost signal)", "short": "short piece"}
        lines.append("cut out     " + "; ".join(
            f"{len(v)} x {what.get(k, k)} ({sum(c.duration_s for c in v):.0f} s, "
            f"{sum(c.end_m - c.start_m for c in v):.0f} m)" for k, v in kinds.items()))
        for c in cuts:
            if c.step_removed and abs(c.elevation_step_m) >= 1.0 or c.duration_s >= 120:
                lines.append(f"            {c.describe()}")
    for row in r.segments[~r.segments["compared"]].itertuples():
        lines.append(f"left out    km {row.start_m / 1000:.2f}-{row.end_m / 1000:.2f}: {row.left_out}")
    lines += [f"note        {n}" for n in r.notes]
    return "\n".join(lines)


def _mmss(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 60}:{s % 60:02d}"
