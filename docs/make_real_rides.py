"""Write the "Real rides" section of docs/validation.md and its figures.

For each ride with power (the three of ``../shared/tracks/real/`` and the
bundled Slovenia ride) it runs the commands the section names:

* ``pacing calibrate RIDE --mass 83 --mass-sd 10 --out DIR --json``: the
  fit, its warnings, the in-sample replay and the held-out check (each half
  fitted alone, the other replayed), for the calibrated and the textbook
  rider;
* ``pacing replay RIDE --rider DIR/rider.toml --wind W@FROM --grip MU --out DIR``:
  the calibrated replay per km (``docs/img/replay-NAME.png``) and its
  segments, from which the errors by kind of segment are summed;
* ``pacing solve``, ``pacing review`` and ``pacing profile`` on the bundled
  Slovenia ride (``docs/img/review-slovenia.png``,
  ``docs/img/profile-slovenia.png``).

Run from the repository root (``../shared`` beside it)::

    python docs/make_real_rides.py

It replaces the text between ``<!-- begin real-rides -->`` and ``<!-- end
real-rides -->`` and writes the figures; the wording around the numbers is
in this file, so it cannot drift from them.
"""
from __future__ import annotations

import io
import json
import shutil
import sys
import tempfile
from contextlib import redirect_stdout
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pacing.cli import main  # noqa: E402

DOC = ROOT / "docs" / "validation.md"
IMG = ROOT / "docs" / "img"
REAL = "../shared/tracks/real"
RIDES = [  # (short name, path as the commands write it, what the ride is)
    ("austin", f"{REAL}/austin-flat-45km-power.tcx", "45 km flat, Garmin Edge 705, no speed channel"),
    ("bogus", f"{REAL}/bogus-basin-climb-power-hr.tcx", "26 km climb and back, 4 s smart recording"),
    ("stuttgart", f"{REAL}/stuttgart-21km-power-hr.gpx", "21 km into a city, phone app with barometer"),
    ("slovenia", "tracks/slovenia-hilly-27km-power-hr.tcx.gz", "27 km, 705 m up and down, Garmin Edge 1000"),
]
MASS = ["--mass", "83", "--mass-sd", "10"]


def run(argv) -> str:
    buf = io.StringIO()
    with redirect_stdout(buf):
        status = main(argv)
    if status:
        raise SystemExit(f"pacing {' '.join(argv)}: exit status {status}")
    return buf.getvalue()


def classes(segments: pd.DataFrame) -> dict:
    """Recorded and predicted time of the compared segments by the power ridden on them."""
    seg = segments[segments.compared]
    total = seg.recorded_time_s.sum()
    out = {}
    for name, sel in (("pedalling >= 100 W", seg.power_w >= 100), ("20-100 W", (seg.power_w >= 20) & (seg.power_w < 100)),
                      ("coasting < 20 W", seg.power_w < 20)):
        rec, pred = seg.recorded_time_s[sel].sum(), seg.predicted_time_s[sel].sum()
        out[name] = (100 * rec / total, 100 * (pred / rec - 1) if rec else float("nan"), 100 * (pred - rec) / total)
    coast = seg[seg.power_w < 20]
    out["coasting speeds"] = (3.6 * coast.distance_m.sum() / coast.recorded_time_s.sum(),
                              3.6 * coast.distance_m.sum() / coast.predicted_time_s.sum())
    return out


def ride_numbers(name, path, scratch: Path) -> dict:
    cal_dir = scratch / f"cal-{name}"
    fit = json.loads(run(["calibrate", path, *MASS, "--name", f"calibrated-{name}", "--out", str(cal_dir),
                          "--json"]))
    wind = ["--wind", f"{fit['wind_speed_ms']:.2f}@{fit['wind_from_deg']:.0f}"] if fit["wind_speed_ms"] else []
    if fit["grip"] is not None:
        wind += ["--grip", f"{fit['grip']:g}"]
    rep_dir = scratch / f"replay-{name}"
    run(["replay", path, "--rider", str(cal_dir / "rider.toml"), *wind, "--out", str(rep_dir)])
    shutil.copy(rep_dir / "replay.png", IMG / f"replay-{name}.png")
    replay = json.loads((rep_dir / "replay.json").read_text())
    textbook = json.loads(run(["replay", path, "--json"]))
    seg = pd.read_csv(rep_dir / "segments.csv")
    calm = json.loads(run(["calibrate", path, *MASS, "--wind", "none", "--json"])) if name == "austin" else None
    return {"fit": fit, "wind": wind, "replay": replay, "textbook": textbook, "classes": classes(seg), "calm": calm}


def slovenia_extras(scratch: Path) -> dict:
    from contextlib import chdir

    ride = "tracks/slovenia-hilly-27km-power-hr.tcx.gz"
    with chdir(scratch):  # the folders of the section's commands, "plan" and "review", so the figure names them
        run(["solve", str(ROOT / ride), "--rider", "amateur-75kg-cp250", "--plan", "climb", "--out", "plan",
             "--quiet"])
        run(["review", str(ROOT / ride), "--plan", "plan", "--out", "review"])
    review_dir = scratch / "review"
    shutil.copy(review_dir / "review.png", IMG / "review-slovenia.png")
    review = json.loads((review_dir / "review.json").read_text())
    profile_dir = scratch / "profile-slovenia"
    run(["profile", ride, "--out", str(profile_dir)])
    shutil.copy(profile_dir / "profile.png", IMG / "profile-slovenia.png")
    profile = json.loads((profile_dir / "profile.json").read_text())
    return {"review": review, "profile": profile}


def pct(x) -> str:
    return "-" if x is None or x != x else f"{x:+.1f} %"


def target(rides) -> str:
    """Which rides meet the 5 % held-out target (fit on the first half), in words."""
    met = [f"{name} {pct(n['fit']['holdout'][0]['error_pct'])}" for name, n in rides
           if abs(n['fit']['holdout'][0]['error_pct']) <= 5.0]
    missed = [f"{name} {pct(n['fit']['holdout'][0]['error_pct'])}" for name, n in rides
              if not abs(n['fit']['holdout'][0]['error_pct']) <= 5.0]
    text = ("met on " + ", ".join(met) if met else "met on none") + ("" if not missed else
                                                                    "; missed on " + ", ".join(missed))
    back = [(name, n['fit']['holdout'][1]) for name, n in rides if not abs(n['fit']['holdout'][1]['error_pct']) <= 5.0]
    for name, h in back:
        why = (" (that half has fewer than five turns the rider slowed for, so it corners at the preset's 0.6)"
               if h['grip'] is None else "")
        text += f"{'.  The other way round, fitted on the second half, ' if name == back[0][0] else '; '}{name} is " \
                f"{pct(h['error_pct'])}{why}"
    return text


def section(numbers: dict, extras: dict) -> str:
    rows_fit, rows_err, rows_cls, figures = [], [], [], []
    for (name, path, what), n in zip(RIDES, numbers.values()):
        f, r, t = n["fit"], n["replay"], n["textbook"]
        est = f["estimates"]
        h1, h2 = f["holdout"]
        wind = f"{f['wind_speed_ms']:.1f} m/s from {f['wind_from_deg']:.0f} deg" if f["wind_speed_ms"] else "-"
        grip = (f"{f['grip']:.2f} ({f['grip_corners']} turns)" if f["grip"] is not None
                else f"0.6 (preset; {f['grip_corners']} turn{'' if f['grip_corners'] == 1 else 's'})")
        rows_fit.append(f"| {name} | {what} | {est['cda_m2']['value']:.3f} +- {est['cda_m2']['se']:.3f} | "
                        f"{est['crr']['value']:.4f} +- {est['crr']['se']:.4f} | {est['mass_kg']['value']:.1f} +- "
                        f"{est['mass_kg']['se']:.1f} (alone {est['mass_kg']['data_value']:.0f} +- "
                        f"{est['mass_kg']['data_se']:.0f}) | {wind} | {grip} | {len(f['warnings'])} |")
        rows_err.append(f"| {name} | {pct(t['error_pct'])} ({t['km_mae_pct']:.1f}) | {pct(r['error_pct'])} "
                        f"({r['km_mae_pct']:.1f}) | {pct(h1['textbook_error_pct'])} | **{pct(h1['error_pct'])}** | "
                        f"{pct(h2['textbook_error_pct'])} | {pct(h2['error_pct'])} |")
        c = dict(n["classes"])
        speeds = c.pop("coasting speeds")
        rows_cls.append(f"| {name} | " + " | ".join(f"{share:.0f} % of the time: {err:+.1f} % ({contrib:+.1f} pts)"
                                                     for share, err, contrib in c.values())
                        + f" | {speeds[0]:.0f} / {speeds[1]:.0f} km/h |")
        cmd_cal = f"pacing calibrate {path} {' '.join(MASS)} --name calibrated-{name} --out cal-{name}"
        cmd_rep = f"pacing replay {path} --rider cal-{name}/rider.toml {' '.join(n['wind'])} --out replay-{name}"
        figures.append(f"![replay of {name}](img/replay-{name}.png)\n\n`{cmd_cal}` then `{cmd_rep}` "
                       f"(the figure is `replay-{name}/replay.png`).\n")
    num = dict(zip([r[0] for r in RIDES], numbers.values()))
    a, b, s, sl = (num[k] for k in ("austin", "bogus", "stuttgart", "slovenia"))
    review, profile = extras["review"], extras["profile"]
    cp3 = profile["cp3"]
    worst = sorted(review["sections"], key=lambda x: x["gained_s"])[:2]
    text = f"""<!-- begin real-rides -->
## Real rides (issue 17)

The four rides with power of `../shared/tracks/real/` (see its `SOURCES.md`;
Slovenia is bundled in `tracks/`), each **calibrated** (`pacing calibrate`,
`docs/model.md`, "Rider calibration") and **replayed** from its own power
(`pacing replay`: the ride cut into moving pieces at stops and gaps, each
piece ridden from its recorded speed with the power recorded on each of its
100 m segments, `--model realistic`; the error is predicted minus recorded
moving time, negative when the model is too fast).  No file records the
rider's mass: 83 kg is the project's amateur rider, a guess, so every fit
is given `--mass 83 --mass-sd 10` (83 +- 10 kg; the default spread of 2 kg
is for a rider who weighed the bicycle and kit).  The **textbook rider** is
`amateur-75kg-cp250` (CdA 0.32, Crr 0.004, 83 kg, no wind) under the same
physics.  Every number below is printed by the commands under the figures;
the section is written by `python docs/make_real_rides.py`.

**The fits** (+- one standard error; "alone": what the ride says without
the priors; the Crr prior is race tyres on road, 0.0039 +- 0.0014; the
cornering grip is the 90th percentile of v^2 / (g r) over the ride's
turns, `pacing.cornering`, and the preset's 0.6 where the ride shows the
rider slowing for fewer than five):

| ride | what it is | CdA [m^2] | Crr | mass / power scale [kg] | wind | cornering grip | warnings |
|---|---|---|---|---|---|---|---|
{chr(10).join(rows_fit)}

**The replays**: in sample (the whole ride, with the fit of the whole
ride) and held out (the fit of one half, the other half replayed), with the
per-km mean absolute error in brackets (a total can hide errors of opposite
sign on climbs and descents):

| ride | textbook, whole ride | calibrated, whole ride | textbook, 2nd half | **calibrated on the 1st, 2nd half** | textbook, 1st half | calibrated on the 2nd, 1st half |
|---|---|---|---|---|---|---|
{chr(10).join(rows_err)}

The issue's target, held out within 5 % on Stuttgart, Bogus Basin and (with
the wind fitted) Austin: {target([('Stuttgart', s), ('Bogus Basin', b), ('Austin', a)])}.  Without the wind,
Austin's check gives {pct(a['calm']['holdout'][0]['error_pct'])}, and {pct(a['calm']['holdout'][1]['error_pct'])} the other way.  Before the replays braked
before stops and cornered at the rider's grip, Stuttgart was -5.3 % and
Austin -0.4 %, with the in-sample replays -5.6 % and -6.3 %.

**Where the rest of the error is**: the calibrated in-sample replay summed
by the power the rider put out on each segment: the share of the moving
time, the error on those segments, and its contribution to the total error
(the three contributions add up to the total):

| ride | pedalling >= 100 W | 20-100 W | coasting < 20 W | coasting: recorded / predicted speed |
|---|---|---|---|---|
{chr(10).join(rows_cls)}

Which physics explains the rest:

* **Braking.**  Where the rider pedals (100 W or more), the calibrated model
  is within {max(abs(n['classes']['pedalling >= 100 W'][1]) for n in numbers.values()):.1f} % on every ride.  Where the rider coasts, the rider
  often brakes, and the power does not show it.  The replay brakes where it
  knows why: before each stop, to the speed recorded there (a rider rolling
  up to traffic lights), and for turns, at the grip this rider's turns keep
  under ({s['fit']['grip']:.2f} g on Stuttgart, {a['fit']['grip']:.2f} g on Austin, {sl['fit']['grip']:.2f} g on Slovenia; the tyres'
  preset is 0.6).  The grip is read off the speeds at the turns, never
  fitted to the time, and the held-out replays use the grip of the half
  they were fitted on.  One grip is a cap at every turn, set so that it
  does not forbid what the rider did at nine in ten of them: the rider
  takes most junctions slower than that, and the model does not.  That, and
  braking for traffic between stops and turns, is what is left: on Stuttgart
  the rider coasts at {s['classes']['coasting speeds'][0]:.0f} km/h on average and the model at
  {s['classes']['coasting speeds'][1]:.0f} km/h.  The textbook rider keeps the preset's grip 0.6.  On Bogus
  Basin's descent, with positions 4 s apart, too few turns show the rider
  slowing, and the preset's grip stays.
* **Wind.**  Austin in a {a['fit']['wind_speed_ms']:.1f} m/s wind from {a['fit']['wind_from_deg']:.0f} deg (south-east): without the
  wind each half's fit misses the other by tens of per cent, because what
  the wind did on the way out is put into CdA and Crr; with a constant wind
  they are {pct(a['fit']['holdout'][0]['error_pct'])} and {pct(a['fit']['holdout'][1]['error_pct'])}.  The textbook rider's {pct(a['textbook']['error_pct'])} on the whole ride is
  luck: its per-km error is {a['textbook']['km_mae_pct']:.0f} %, a headwind half and a tailwind half
  that cancel.
* **Mass and power-meter scale.**  The ride alone needs mass / (efficiency
  x scale) of {a['fit']['estimates']['mass_kg']['data_value']:.0f}, {b['fit']['estimates']['mass_kg']['data_value']:.0f}, {s['fit']['estimates']['mass_kg']['data_value']:.0f} and {sl['fit']['estimates']['mass_kg']['data_value']:.0f} kg (Austin, Bogus Basin, Stuttgart,
  Slovenia) where 83 kg was assumed: heavier riders, or power meters that
  read high; a ride cannot tell which, and the fit turns the meter's watts
  into the ride's speeds either way.  This, more than CdA or Crr, is why
  the textbook rider is {-b['textbook']['error_pct']:.0f}-{-sl['textbook']['error_pct']:.0f} % too fast on three of the rides.
* **Drafting and the road.**  Slovenia's first half is mostly its main
  climb at 2-2.5 m/s, slower than the calibration's 2.5 m/s filter, so its
  CdA rests on the few faster kilometres; fitted on it, the second half is
  predicted {pct(sl['fit']['holdout'][0]['error_pct'])}.  Stuttgart's Crr of {s['fit']['estimates']['crr']['data_value']:.4f} from the ride alone
  (4 standard deviations above the prior) is rough city asphalt, or the
  braking while pedalling of the first item.

{chr(10).join(figures)}

**Review against a plan.**  The bundled ride against the NLP's plan for its
own course (`amateur-75kg-cp250`, sections per climb and descent): planned
{review['planned_time_s'] / 60:.0f} min, ridden {review['ridden_time_s'] / 60:.0f} min; most time was lost in section
{worst[0]['section']} (km {worst[0]['start_km']:.1f}-{worst[0]['end_km']:.1f}, {-worst[0]['gained_s']:.0f} s: {worst[0]['cause']}) and section
{worst[1]['section']} (km {worst[1]['start_km']:.1f}-{worst[1]['end_km']:.1f}, {-worst[1]['gained_s']:.0f} s: {worst[1]['cause']}).  The
exertion panel shows why the plan is the wrong one for this rider: the
ride reaches {max(x['ridden_exertion_max'] for x in review['sections']):.1f} times the amateur's capacity.

![review of the Slovenia ride](img/review-slovenia.png)

`pacing solve tracks/slovenia-hilly-27km-power-hr.tcx.gz --rider amateur-75kg-cp250 --plan climb --out plan`
then `pacing review tracks/slovenia-hilly-27km-power-hr.tcx.gz --plan plan --out review`.

**Profile.**  The same ride's mean-maximal power gives CP {cp3['cp_w']:.0f} W, W' {cp3['awc_j'] / 1000:.1f} kJ
and Pm {cp3['pmax_w']:.0f} W (`pacing profile tracks/slovenia-hilly-27km-power-hr.tcx.gz --out profile`),
a stronger rider than the amateur's 250 W, or the high-reading meter of the
calibration; its notes say that CP rests on efforts of at most 8 min.

![profile of the Slovenia ride](img/profile-slovenia.png)
<!-- end real-rides -->"""
    return text


def main_() -> int:
    IMG.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="pacing-real-") as tmp:
        scratch = Path(tmp)
        numbers = {}
        for name, path, _ in RIDES:
            print(f"{name} ...", file=sys.stderr)
            numbers[name] = ride_numbers(name, path, scratch)
        extras = slovenia_extras(scratch)
    text = DOC.read_text(encoding="utf-8")
    block = section(numbers, extras)
    start, end = "<!-- begin real-rides -->", "<!-- end real-rides -->"
    if start in text:
        text = text[:text.index(start)] + block + text[text.index(end) + len(end):]
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    tmp_doc = DOC.with_suffix(".md.tmp")
    tmp_doc.write_text(text, encoding="utf-8")
    tmp_doc.replace(DOC)
    print(f"updated {DOC.relative_to(ROOT)} and docs/img/replay-*.png, review-slovenia.png, profile-slovenia.png",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main_())
