"""Review a ride against its plan: where was time gained or lost, and why.

A plan (`pacing.plan.power_plan`, the ``plan.csv`` that ``pacing solve
... --out DIR`` writes) gives each section of the course its target power,
its split time and the exertion at its end.  `review` lays a recorded ride
over it:

* **Where the rider was.**  The ride's distance along its path
  (`pacing.ride.path_m`), scaled to the plan's course length (the path of
  1 Hz positions is a little longer than the cleaned course); a ride more
  than `length_tolerance` longer or shorter than the course is named in
  the notes (another course, or a detour).
* **Per section**: the time from entering to leaving it (the first time
  the rider passed each edge), the time stopped inside it (`pacing.pieces`:
  slower than the stop speed), the time-weighted mean power over it, and
  the time gained (plan minus ride; positive: faster than planned), also
  accumulated along the course.
* **Exertion along the ride**: the plan's fatigue model (the report's
  three-parameter exertion, or W'bal) run over the ride's power per second
  (`pacing.profile.power_per_second`: a pause is rest), beside the plan's
  exertion at each section's end.
* **Why**: each section that lost time is put down to its main cause: the
  stops in it, riding below the planned power, or neither (the same power
  but slower than the model: wind, braking, the road, the model).

References
----------
.. [1] ECMI Modelling Week 2009, group 10, eqs. (10)-(14).
.. [2] P. F. Skiba et al., Eur. J. Appl. Physiol. 115, 703-713, 2015.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError
from .options import Options, option

#: The columns of a plan review needs.
PLAN_COLUMNS = ("section", "kind", "start_km", "end_km", "distance_m", "grade_pct", "target_power_w",
                "split_time_s", "elapsed_s", "exertion_end")
#: Columns of `Review.table`.
COLUMNS = ["section", "kind", "start_km", "end_km", "distance_m", "grade_pct", "planned_power_w", "ridden_power_w",
           "power_diff_w", "planned_time_s", "ridden_time_s", "stopped_s", "gained_s", "cumulative_gained_s",
           "planned_exertion_end", "ridden_exertion_end", "ridden_exertion_max", "cause"]
#: Ridden power within this share of the plan's counts as the planned power.
POWER_SHARE = 0.05
FATIGUE = ("cp3", "wbal")


@dataclass(frozen=True)
class ReviewOptions(Options):
    """How a ride is laid over a plan (`review`)."""

    label = "review option"

    fatigue: str | None = option(None, "exertion model of the review (default: W'bal for a realistic plan, the "
                                 "report's otherwise)", kind="choice", choices=FATIGUE, nullable=True)
    stop_speed_ms: float = option(1.0, "slower is standing (time stopped)", unit="m/s", low=0.05, high=5.0,
                                  flag="--stop-speed")
    max_gap_s: float = option(10.0, "a longer step between samples is a pause (0 W)", unit="s", low=1.0,
                              high=600.0, flag="--max-gap")
    length_tolerance: float = option(0.03, "a ride longer or shorter than the plan's course by more is named",
                                     unit="-", low=0.0, high=1.0, flag="")


def read_plan(folder) -> tuple[pd.DataFrame, dict]:
    """``plan.csv`` and ``summary.json`` of a ``pacing solve ... --out`` folder (the summary may be absent)."""
    import pandas as pd  # on demand: the command line imports this module for every command

    folder = Path(folder)
    path = folder / "plan.csv"
    if not path.is_file():
        raise InputError(f"{folder}: no plan.csv (write one with: pacing solve COURSE --out {folder})")
    try:
        frame = pd.read_csv(path)
    except (ValueError, OSError, pd.errors.ParserError) as exc:
        raise InputError(f"{path}: not a plan ({' '.join(str(exc).split())})") from None
    missing = [c for c in PLAN_COLUMNS if c not in frame.columns]
    if missing:
        raise InputError(f"{path}: not a plan of pacing solve: no column {', '.join(missing)}")
    numbers = frame[[c for c in PLAN_COLUMNS if c != "kind"]]
    if not np.isfinite(numbers.to_numpy(dtype=float)).all() or len(frame) == 0:
        raise InputError(f"{path}: a plan needs a finite number in every cell")
    if (np.diff(frame["start_km"]) <= 0).any() or not np.allclose(frame["start_km"][1:], frame["end_km"][:-1]):
        raise InputError(f"{path}: the sections must follow each other along the course")
    summary = {}
    if (folder / "summary.json").is_file():
        try:
            summary = json.loads((folder / "summary.json").read_text())
        except (ValueError, OSError) as exc:
            raise InputError(f"{folder / 'summary.json'}: not JSON ({exc})") from None
    return frame, summary


@dataclass(frozen=True, eq=False)
class Review:
    """A ride against its plan (module doc).

    Attributes
    ----------
    table : pandas.DataFrame
        One row per plan section, `COLUMNS`: times [s], powers [W],
        exertion [-], ``gained_s`` positive where the ride was faster.
    along : pandas.DataFrame
        The ride per second: ``km`` (on the plan's course), ``power_w``,
        ``exertion``.
    ride, plan, rider, fatigue : str
    notes : tuple of str
    """

    table: pd.DataFrame
    along: pd.DataFrame
    ride: str
    plan: str
    rider: str
    fatigue: str
    notes: tuple = field(default=())

    @property
    def planned_time_s(self) -> float:
        return float(self.table["planned_time_s"].sum())

    @property
    def ridden_time_s(self) -> float:
        return float(self.table["ridden_time_s"].sum())

    @property
    def stopped_s(self) -> float:
        return float(self.table["stopped_s"].sum())

    def losses(self, n: int = 3) -> pd.DataFrame:
        """The `n` sections that lost most time."""
        lost = self.table[self.table["gained_s"] < 0]
        return lost.nsmallest(n, "gained_s")

    def summary(self) -> dict:
        return {"ride": self.ride, "plan": self.plan, "rider": self.rider, "fatigue": self.fatigue,
                "planned_time_s": self.planned_time_s, "ridden_time_s": self.ridden_time_s,
                "stopped_s": self.stopped_s, "gained_s": self.planned_time_s - self.ridden_time_s,
                "sections": self.table.to_dict("records"), "notes": list(self.notes)}

    def to_text(self) -> str:
        from .result import hms

        gained = self.planned_time_s - self.ridden_time_s
        lines = [f"ride {self.ride} against the plan {self.plan} (rider {self.rider}, exertion {self.fatigue})",
                 f"{'#':>3} {'kind':<7} {'km':>11} {'plan W':>6} {'rode W':>6} {'plan':>7} {'rode':>7} "
                 f"{'stop':>5} {'gained':>7} {'total':>7} {'E plan':>6} {'E rode':>6}  cause"]
        for r in self.table.itertuples(index=False):
            lines.append(f"{r.section:>3} {r.kind:<7} {r.start_km:>5.1f}-{r.end_km:<5.1f} {r.planned_power_w:>6.0f} "
                         f"{r.ridden_power_w:>6.0f} {_mmss(r.planned_time_s):>7} {_mmss(r.ridden_time_s):>7} "
                         f"{r.stopped_s:>5.0f} {r.gained_s:>+7.0f} {r.cumulative_gained_s:>+7.0f} "
                         f"{r.planned_exertion_end:>6.2f} {r.ridden_exertion_end:>6.2f}  {r.cause}")
        lines.append(f"planned {hms(self.planned_time_s)}, ridden {hms(self.ridden_time_s)} "
                     f"({hms(self.stopped_s)} of it stopped): {'gained' if gained >= 0 else 'lost'} "
                     f"{abs(gained):.0f} s")
        worst = self.losses()
        if len(worst):
            lines.append("most time lost: " + "; ".join(
                f"section {r.section} (km {r.start_km:.1f}-{r.end_km:.1f}, {-r.gained_s:.0f} s: {r.cause})"
                for r in worst.itertuples()))
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)


def _mmss(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 60}:{s % 60:02d}"


def review(ride, plan, rider, options: ReviewOptions | dict | None = None, *, plan_name: str = "plan",
           model_name: str = "report", **fields) -> Review:
    """Lay a recorded ride over a plan's sections (module doc).

    Parameters
    ----------
    ride : pandas.DataFrame or path
        A ride with times, positions and power (`pacing.ride.read_ride`).
    plan : pandas.DataFrame or path
        A plan table (`pacing.plan.power_plan`), or a ``pacing solve --out``
        folder (`read_plan`).
    rider : Rider
        Whose exertion is computed (the plan's rider).
    options : ReviewOptions or mapping, optional
    model_name : str
        The plan's model (its summary's ``model``), for the default fatigue model.

    Raises
    ------
    InputError
        A bad plan folder, a ride without positions, times or power.
    """
    from .ride import as_ride, path_m, ride_name

    opts = ReviewOptions.make(options, **fields)
    if isinstance(plan, (str, Path)):
        plan_name = Path(plan).name
        plan, summary = read_plan(plan)
        model_name = summary.get("model", model_name)
    ride = as_ride(ride)
    fatigue = opts.fatigue or ("wbal" if model_name == "realistic" else "cp3")
    notes = []
    length_m = float(plan["end_km"].iloc[-1]) * 1000.0
    t, km = _position_on_plan(ride, path_m(ride), length_m, opts, notes)
    along = _exertion_along(ride, t, km, rider, fatigue, opts, notes)
    table = _sections(plan, along, t, km, _stopped(ride, opts), notes)
    top = float(along["exertion"].max())
    if top > 1.05:
        notes.append(f"the ride's exertion reaches {top:.2f} of this rider's capacity: the rider who rode it is "
                     "stronger than the plan's (CP, W'), or the power meter reads high; `pacing profile` on the "
                     "ride fits its rider")
    return Review(table=table, along=along, ride=Path(ride_name(ride)).name, plan=plan_name, rider=rider.name,
                  fatigue=fatigue, notes=tuple(notes))


def _position_on_plan(ride, path, length_m, opts, notes):
    """Time and position on the plan's course [km] of every sample."""
    t = np.asarray(ride["time_s"], dtype=float)
    if path[-1] <= 0:
        raise InputError("the ride does not move")
    ratio = path[-1] / length_m
    if abs(ratio - 1.0) > opts.length_tolerance:
        notes.append(f"the ride is {100 * (ratio - 1):+.1f} % longer than the plan's course ({path[-1] / 1000:.2f} "
                     f"against {length_m / 1000:.2f} km): is it the same course? positions are scaled to it")
    return t, path / ratio / 1000.0


def _exertion_along(ride, t, km, rider, fatigue, opts, notes) -> pd.DataFrame:
    from .fatigue import cumulative_exertion, exertion_rate, wbal_exertion
    from .profile import power_per_second

    p = power_per_second(ride, opts.max_gap_s)
    grid = t[0] + np.arange(len(p))
    if fatigue == "wbal":
        e = wbal_exertion(p, np.ones_like(p), cp_w=rider.cp_w, awc_j=rider.awc_j)
    else:
        cap = 0.999 * rider.pmax_w
        if (p > cap).any():
            notes.append(f"{int((p > cap).sum())} s above the rider's Pm {rider.pmax_w:g} W counted at Pm: "
                         "the three-parameter exertion is infinite there")
        e = cumulative_exertion(exertion_rate(np.minimum(p, cap), pmax_w=rider.pmax_w, cp_w=rider.cp_w,
                                              awc_j=rider.awc_j))
    import pandas as pd

    return pd.DataFrame({"time_s": grid, "km": np.interp(grid, t, km), "power_w": p, "exertion": e})


def _stopped(ride, opts) -> np.ndarray:
    """Whether the rider stood during each second of `power_per_second`'s grid."""
    from .ride import path_m

    t = np.asarray(ride["time_s"], dtype=float)
    s = path_m(ride)
    grid = t[0] + np.arange(int(round(t[-1] - t[0])) + 1)
    pos = np.interp(grid, t, s)
    speed = np.gradient(pos)  # per 1 s
    window = 5
    smooth = np.convolve(speed, np.ones(window) / window, mode="same")
    return smooth < opts.stop_speed_ms


def _crossing_times(t, km, edges_km):
    """The first time the rider passed each edge [s] (the position never decreases)."""
    pos = np.maximum.accumulate(km)
    uniq, first = np.unique(pos, return_index=True)
    return np.interp(edges_km, uniq, t[first])


def _sections(plan, along, t, km, stopped, notes) -> pd.DataFrame:
    edges = np.append(plan["start_km"].to_numpy(float), float(plan["end_km"].iloc[-1]))
    times = _crossing_times(t, km, edges)
    if km.max() < edges[-1] * 0.999:
        notes.append(f"the ride ends at km {km.max():.2f} of the plan's {edges[-1]:.2f}: the last sections are "
                     "partly unridden")
    grid = along["time_s"].to_numpy()
    work = np.concatenate([[0.0], np.cumsum(along["power_w"].to_numpy())])  # J, at the start of each second
    stop_cum = np.concatenate([[0.0], np.cumsum(stopped[:len(grid)])])
    e = along["exertion"].to_numpy()
    rows = []
    for i, r in enumerate(plan.itertuples(index=False)):
        a, b = times[i], times[i + 1]
        ridden = max(b - a, 1e-9)
        joules = np.interp(b - grid[0], np.arange(len(work)), work) - np.interp(a - grid[0], np.arange(len(work)), work)
        stop = float(np.interp(b - grid[0], np.arange(len(stop_cum)), stop_cum)
                     - np.interp(a - grid[0], np.arange(len(stop_cum)), stop_cum))
        inside = (grid >= a) & (grid <= b)
        rows.append({
            "section": int(r.section), "kind": r.kind, "start_km": float(r.start_km), "end_km": float(r.end_km),
            "distance_m": float(r.distance_m), "grade_pct": float(r.grade_pct),
            "planned_power_w": float(r.target_power_w), "ridden_power_w": joules / ridden,
            "planned_time_s": float(r.split_time_s), "ridden_time_s": ridden, "stopped_s": stop,
            "planned_exertion_end": float(r.exertion_end),
            "ridden_exertion_end": float(np.interp(b, grid, e)),
            "ridden_exertion_max": float(e[inside].max()) if inside.any() else float(np.interp(b, grid, e))})
    import pandas as pd

    table = pd.DataFrame(rows)
    table["power_diff_w"] = table["ridden_power_w"] - table["planned_power_w"]
    table["gained_s"] = table["planned_time_s"] - table["ridden_time_s"]
    table["cumulative_gained_s"] = table["gained_s"].cumsum()
    table["cause"] = [_cause(r) for r in table.itertuples()]
    return table[COLUMNS]


def _cause(r) -> str:
    """What most likely made a section slower or faster than planned."""
    if r.gained_s >= 0:
        return "faster than planned" + (f" ({r.power_diff_w:+.0f} W)" if abs(r.power_diff_w) > 0.5 else "")
    lost = -r.gained_s
    if r.stopped_s >= 0.5 * lost:
        return f"stopped {r.stopped_s:.0f} s"
    if r.power_diff_w < -POWER_SHARE * r.planned_power_w:
        return f"{-r.power_diff_w:.0f} W below the plan"
    if r.power_diff_w > POWER_SHARE * r.planned_power_w:
        return f"{r.power_diff_w:.0f} W above the plan and still slower: wind, braking or the model"
    return "at the planned power but slower: wind, braking, the road or the model"


__all__ = ["COLUMNS", "Review", "ReviewOptions", "read_plan", "review"]
