"""Targets a rider can hold: one power per section, solved for, not averaged.

The optimal plan has one power per segment; a rider holds one number per
section.  Averaging the optimum over sections loses much of its gain (the
average is too little for a climb and wasted on the descent that follows).
Here the sections are chosen first, and then each section's power is the
solution of the NLP with one power per section (`NLPOptions.sections_m`,
under the optimum's own model): the fastest plan that holds those targets
and never exhausts the rider.

Sections (`section_edges`):

``"climb"``
    the terrain's climbs, descents and flats (`pacing.plan.terrain_sections`);
``"km"``
    one per kilometre;
``targets=N``
    N sections chosen by least-squares segmentation of the optimum's power
    (time-weighted, `segment_optimum`): a dynamic programme that places the
    N - 1 changes of target where the optimal power changes most.

`gain_kept` says what the held plan keeps of the optimum's gain over
constant critical power; `gain_kept_curve` tabulates it against the number
of targets, so a rider can choose how many numbers to hold.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .errors import InputError, SolveError
from .plan import PLAN_BY, aggregate, km_edges, terrain_sections
from .result import Result

#: Shortest section `segment_optimum` makes [m] (30 s at 40 km/h, as pacing.plan.MIN_SECTION_M).
MIN_TARGET_M = 100.0
#: Largest number of blocks the segmentation works on (longer courses are first cut into this many).
MAX_BLOCKS = 1500
#: How many targets a plan may ask for.
TARGETS_RANGE = (1, 500)
#: Numbers of targets of the gain-kept curve.
CURVE_COUNTS = (5, 10, 20, 50, 100, 200)
#: Methods whose result is an optimum whose held targets are solved for (others' plans are their averages).
OPTIMA = ("nlp", "exact")


def segment_optimum(result: Result, n_sections: int, *, min_length_m: float = MIN_TARGET_M) -> np.ndarray:
    """Edges [m] of the `n_sections` sections that fit `result`'s power best (least squares).

    Minimises ``sum_k sum_{i in k} t_i (P_i - P_k)^2`` over the section
    boundaries (segment ends), P_k the time-weighted mean power of section
    k, with sections at least `min_length_m` long: the classic optimal
    segmentation by dynamic programming, O(K n^2) on at most `MAX_BLOCKS`
    blocks of segments.

    Returns
    -------
    numpy.ndarray
        Increasing distances from 0 to the course length [m] (``n + 1``
        values for n sections; fewer sections when the course is too short).
    """
    if isinstance(n_sections, bool) or not isinstance(n_sections, (int, np.integer)) or n_sections < 1:
        raise InputError(f"the number of targets must be a positive whole number, got {n_sections!r}")
    course = result.course
    points = course.cumulative_m
    # blocks of whole segments (at most MAX_BLOCKS), their time, work and squared power
    bounds = np.unique(np.round(np.linspace(0, course.n_segments, min(course.n_segments, MAX_BLOCKS) + 1)))
    bounds = bounds.astype(int)
    t, p = np.asarray(result.time_s), np.asarray(result.power_w)
    s0 = np.concatenate([[0.0], np.cumsum(t)])[bounds]
    s1 = np.concatenate([[0.0], np.cumsum(t * p)])[bounds]
    s2 = np.concatenate([[0.0], np.cumsum(t * p * p)])[bounds]
    x = points[bounds]
    m = len(bounds) - 1
    with np.errstate(divide="ignore", invalid="ignore"):
        d0, d1, d2 = (s[None, :] - s[:, None] for s in (s0, s1, s2))
        cost = d2 - d1 * d1 / d0  # cost[j, i]: the squared deviation of blocks j..i-1 from their mean
    length = x[None, :] - x[:, None]
    cost[~((np.arange(m + 1)[None, :] > np.arange(m + 1)[:, None]) & (length >= min(min_length_m, x[-1])))] = np.inf
    k_max = int(min(n_sections, m))
    best = np.full(m + 1, np.inf)
    best[0] = 0.0
    choice = np.zeros((k_max + 1, m + 1), dtype=np.int64)
    layers = [best]
    for k in range(1, k_max + 1):
        total = layers[-1][:, None] + cost
        choice[k] = np.argmin(total, axis=0)
        layers.append(total[choice[k], np.arange(m + 1)])
    k = max(k for k in range(1, k_max + 1) if np.isfinite(layers[k][m]))  # as many as the lengths allow
    cuts, i = [m], m
    for layer in range(k, 0, -1):
        i = int(choice[layer, i])
        cuts.append(i)
    return x[np.array(cuts[::-1])]


def section_edges(result: Result, by: str = "climb", targets: int | None = None) -> np.ndarray:
    """The section edges [m] of a held plan: the terrain's, per km, or `targets` fitted to the optimum."""
    if targets is not None:
        return segment_optimum(result, targets)
    if by == "km":
        return km_edges(result.course)
    if by == "climb":
        return terrain_sections(result.course)
    raise InputError(f"unknown plan segmentation {by!r}; expected one of {', '.join(PLAN_BY)}")


def held_plan(optimum: Result, edges_m, *, options=None) -> Result:
    """The fastest plan with one power per section (edges `edges_m` [m]) under `optimum`'s model.

    Solved by the NLP with held sections (`NLPOptions.sections_m`), started
    from the optimum's section means.  `options` are further NLP options.

    Raises
    ------
    SolveError
        When the NLP does not find a held plan (the message says why).
    """
    from .run import solve
    from .solvers import NLPOptions

    opts = NLPOptions.make(options, sections_m=tuple(np.asarray(edges_m, dtype=float)[:-1]), warm_start=optimum,
                           sensitivities=False)
    held = solve(optimum.course, optimum.rider, "nlp", model=optimum.model, options=opts)
    if not held.success:
        raise SolveError(f"the plan with {len(edges_m) - 1} held targets on {optimum.course.name}: "
                         f"{held.message} (status {held.status})")
    return held


def gain_kept(held: Result, optimum: Result, base: Result) -> dict:
    """What `held` keeps of `optimum`'s gain over `base` (constant critical power).

    Returns ``optimum_gain_s``, ``held_gain_s``, ``kept_pct`` (held gain
    over optimum gain, per cent), ``held_time_s`` and ``held_max_exertion``.
    """
    full = base.total_time_s - optimum.total_time_s
    kept = base.total_time_s - held.total_time_s
    return {"optimum_gain_s": full, "held_gain_s": kept, "kept_pct": 100.0 * kept / full if full > 0 else float("nan"),
            "held_time_s": held.total_time_s, "held_max_exertion": held.max_exertion}


def gain_kept_curve(optimum: Result, base: Result, counts=CURVE_COUNTS, *, options=None) -> pd.DataFrame:
    """Gain kept against the number of targets (sections fitted to the optimum, `segment_optimum`).

    Each held plan is solved from the optimum only: under W'bal the second
    start from the CP3 optimum (`NLPOptions.wbal_cp3_start`) is off unless
    `options` ask for it.  That halves the curve's work, and on the Ventoux
    ride and the Nice-Couillole course no held time came out more than 0.5 s (of 3 to
    6 hours) worse than the better of the two starts.  `rideable_plan`'s own
    targets keep both starts: per climb, the plan from the CP3 start was 5
    to 12 s quicker there.  `options`: further NLP options (a mapping), or an
    `NLPOptions` used as given (its own default keeps both starts).

    Returns
    -------
    pandas.DataFrame
        One row per count: ``targets`` (sections made), ``held_time_s``,
        ``held_gain_s``, ``optimum_gain_s``, ``kept_pct``,
        ``held_max_exertion``.
    """
    if options is None or isinstance(options, Mapping):  # anything else is NLPOptions.make's to take or refuse
        options = {"wbal_cp3_start": False, **(options or {})}
    rows, seen = [], set()
    for count in counts:
        edges = segment_optimum(optimum, int(count))
        if len(edges) - 1 in seen:
            continue
        seen.add(len(edges) - 1)
        held = held_plan(optimum, edges, options=options)
        rows.append({"targets": len(edges) - 1, **gain_kept(held, optimum, base)})
    import pandas as pd  # on demand: the command line imports this module for every command

    return pd.DataFrame(rows, columns=["targets", "held_time_s", "held_gain_s", "optimum_gain_s", "kept_pct",
                                       "held_max_exertion"])


@dataclass(frozen=True)
class RideablePlan:
    """A plan a rider can hold, and what it keeps of the optimum.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per section (`pacing.plan.power_plan`'s columns, from the
        held plan), plus ``constant_elapsed_s`` (constant critical power's
        elapsed time at the row's end) and ``gain_s`` (time gained over it
        by then) [s].
    held : Result
        The held plan itself (its own time and exertion).
    edges_m : numpy.ndarray
        The section edges [m].
    kept : dict
        `gain_kept` of the held plan.
    """

    table: pd.DataFrame
    held: Result
    edges_m: np.ndarray
    kept: dict

    def line(self) -> str:
        """One line for the terminal: what holding the targets keeps."""
        k = self.kept
        return (f"holding these {len(self.table)} targets: {self.held.summary()['time_hms']} "
                f"({k['held_time_s']:.1f} s, max exertion {k['held_max_exertion']:.4f}); you keep "
                f"{k['held_gain_s']:.0f} s of the optimum's {k['optimum_gain_s']:.0f} s ({k['kept_pct']:.1f} %)")


def rideable_plan(result: Result, by: str = "climb", targets: int | None = None, *, base: Result | None = None,
                  options=None) -> RideablePlan:
    """The plan of `result` as targets to hold, solved where `result` is an optimum.

    For an optimum (`OPTIMA`) each section's target is solved for
    (`held_plan`); for any other plan (constant power, the heuristic, a
    simulation) the targets are its own section means, ridden as they are.
    `base` is constant critical power under the same model (computed when
    not given).
    """
    from .run import baseline

    base = base if base is not None else baseline(result.course, result.rider, model=result.model)
    edges = section_edges(result, by, targets)
    if result.method in OPTIMA:
        held = held_plan(result, edges, options=options)
    else:
        from .plan import plan_power, power_plan
        from .simulate import simulate

        held = simulate(result.course, result.rider, plan_power(power_plan(result, by) if targets is None else
                                                               aggregate(result, edges), result.course),
                        model=result.model).replace(method=result.method)
    table = aggregate(held, edges)
    table["constant_elapsed_s"] = aggregate(base, edges)["elapsed_s"].to_numpy()
    table["gain_s"] = table["constant_elapsed_s"] - table["elapsed_s"]
    table.attrs.update(by=f"{targets} targets" if targets is not None else by, course=result.course.name,
                       rider=result.rider.name, method=result.method)
    return RideablePlan(table=table, held=held, edges_m=edges, kept=gain_kept(held, result, base))
