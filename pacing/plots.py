"""Figures of results: the report's figures 2 to 4 redrawn, and two of ours.

Every matplotlib import of the package lives in this module, inside the
functions, so ``import pacing`` never loads matplotlib.  The figures are
made with `matplotlib.figure.Figure` directly, not with ``pyplot``: no
global figure registry, no GUI backend, safe in a web server or a batch
worker, and under any ``MPLBACKEND`` (``Agg`` in the test suite).  In a
notebook, ``%matplotlib inline`` displays a returned figure.

=========================  ==============================================
function                   figure
=========================  ==============================================
`plot_constant_speeds`     report figure 2: speed over the course for
                           several constant powers, elevation below
`plot_power_speed`         report figure 3: power and speed of a plan
                           with the elevation profile
`plot_exertion`            report figure 4: power and exertion over the
                           course
`plot_side_by_side`        several plans (heuristic and NLP) in columns
                           with shared axes
`plot_elevation_power`     the elevation profile filled in the colour of
                           the planned power, with a colour bar
`plot_profile`             a rider profile: the mean-maximal power of the
                           rides, the critical-power curves fitted to it,
                           their spread and the efforts they rest on
`plot_replay`              a replayed ride: predicted against recorded
                           time per km, and the error along the ride
`plot_review`              a ride against its plan: power and time gained
                           or lost per section, and the exertion
=========================  ==============================================

`save_figures` writes them all as PNG (and SVG), each file atomically.

Nothing is written outside the output folder: matplotlib keeps a font
cache in its configuration folder (``~/.cache/matplotlib`` by default), so
unless the user has chosen one with ``MPLCONFIGDIR``, the first figure of
a process points matplotlib at a private temporary folder
(`tempfile.mkdtemp`: unique, mode 0700), removed when the process ends
(`matplotlib_home`).  That costs a font scan of a fraction of a second per
process; a user who wants the cache kept sets ``MPLCONFIGDIR``.

Per-segment quantities are drawn as steps over the segment (the model's
power, speed and time are constant on a segment); exertion and elevation
are point values at segment ends and are drawn as lines.

References
----------
.. [1] ECMI Modelling Week 2009, group 10, "How to finish a cycling race in
   shortest possible time?", figures 2-4.
"""
from __future__ import annotations

import atexit
import io
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from .result import Result, hms

#: Colours of the methods, the same in every figure.
METHOD_COLOURS = {"constant": "0.45", "simulate": "0.45", "heuristic": "tab:orange", "nlp": "tab:blue"}
#: The report's constant powers of section 3 [W], as multiples of its critical power 435 W.
REPORT_POWER_RATIOS = (550 / 435, 1.0, 300 / 435)
DPI = 150
_ELEVATION_COLOUR = "0.55"


# -- helpers ----------------------------------------------------------------
def matplotlib_home() -> str | None:
    """The folder matplotlib may write to: the user's ``MPLCONFIGDIR``, or a private temporary one.

    Called before matplotlib is first imported by pacing.  When matplotlib
    was already imported (by a notebook, say), its configuration is its
    user's and is left alone (returns None).
    """
    if os.environ.get("MPLCONFIGDIR"):
        return os.environ["MPLCONFIGDIR"]
    if "matplotlib" in sys.modules:
        return None
    folder = tempfile.mkdtemp(prefix="pacing-matplotlib-")
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    os.environ["MPLCONFIGDIR"] = folder
    return folder


def _figure(figsize, **kwargs):
    matplotlib_home()
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, layout="constrained", **kwargs)


def _km(course) -> np.ndarray:
    """Distance along the course at every point [km] (n + 1 values)."""
    return course.cumulative_m / 1000.0


def _label(result: Result) -> str:
    names = {"nlp": "NLP (IPOPT)", "heuristic": "heuristic", "constant": "constant", "simulate": "given power"}
    return f"{names.get(result.method, result.method)}: {hms(result.total_time_s)}"


def _colour(result: Result, default: str = "tab:blue") -> str:
    return METHOD_COLOURS.get(result.method, default)


def _elevation(ax, course, *, label: bool = True) -> None:
    km = _km(course)
    z = course.z_m
    ax.fill_between(km, z, z.min() - 0.05 * max(np.ptp(z), 1.0), color=_ELEVATION_COLOUR, alpha=0.35, lw=0)
    ax.plot(km, z, color="0.25", lw=0.8)
    ax.set_xlim(km[0], km[-1])
    ax.set_ylim(z.min() - 0.05 * max(np.ptp(z), 1.0), z.max() + 0.1 * max(np.ptp(z), 1.0))
    if label:
        ax.set_ylabel("elevation [m]")
    ax.grid(True, alpha=0.3)


def _power(ax, result: Result, *, colour=None, label=None, cp_label: bool = True) -> None:
    ax.stairs(result.power_w, _km(result.course), color=colour or _colour(result), lw=1.0, label=label,
              baseline=None, zorder=3)  # above the CP line, which a constant plan lies on
    cp = result.rider.cp_w
    ax.axhline(cp, color="k", ls="--", lw=0.8, alpha=0.7, zorder=2)
    if cp_label:
        ax.annotate(f"CP\n{cp:g} W", xy=(1.0, cp), xycoords=("axes fraction", "data"),
                    xytext=(3, 0), textcoords="offset points", ha="left", va="center", fontsize=8)
    ax.set_ylabel("power [W]")
    top = max(float(np.max(result.power_w)), result.rider.cp_w)
    ax.set_ylim(0, top * 1.15 + 1)
    ax.grid(True, alpha=0.3)


def _speed(ax, result: Result, *, colour=None, label=None) -> None:
    ax.stairs(result.speed_ms * 3.6, _km(result.course), color=colour or _colour(result), lw=1.0, label=label,
              baseline=None)
    ax.set_ylabel("speed [km/h]")
    ax.set_ylim(0, None)
    ax.grid(True, alpha=0.3)


def _exertion(ax, result: Result, *, colour=None, label=None, limit_label: bool = True) -> None:
    e = np.concatenate([[0.0], result.exertion])
    ax.plot(_km(result.course), e, color=colour or _colour(result), lw=1.2, label=label)
    ax.axhline(1.0, color="tab:red", ls="--", lw=0.8)
    if limit_label:
        ax.annotate("exhausted\nE = 1", xy=(1.0, 1.0), xycoords=("axes fraction", "data"), xytext=(3, 0),
                    textcoords="offset points", ha="left", va="center", fontsize=8, color="tab:red")
    ax.set_ylabel("exertion E [-]")
    ax.set_ylim(-0.03, 1.18)
    ax.grid(True, alpha=0.3)


def _title(result: Result) -> str:
    s = result.summary()
    return (f"{_label(result)} on {result.course.name} ({result.course.length_m / 1000:.1f} km), "
            f"rider {result.rider.name}: avg {s['avg_power_w']:.0f} W, {s['avg_speed_kmh']:.1f} km/h, "
            f"final E {s['final_exertion']:.3f}")


# -- the report's figures -----------------------------------------------------
def constant_powers_w(rider) -> list[float]:
    """The report's constant powers scaled to `rider` [W], highest first.

    The report (section 3) rides 550, 435 and 300 W with a critical power of
    435 W; for another rider the same multiples of its critical power are
    used, rounded to 5 W.  For the report's rider this gives 550, 435, 300.
    """
    return [float(5 * round(rider.cp_w * r / 5)) for r in REPORT_POWER_RATIOS]


def plot_constant_speeds(results) -> "Figure":  # noqa: F821
    """Report figure 2: speed over the course for several constant powers.

    Parameters
    ----------
    results : Result or sequence of Result or dict of Result
        Results of constant-power runs on one course (``simulate(course,
        rider, p)``), drawn in the order given.

    Returns
    -------
    matplotlib.figure.Figure
        Speed [km/h] against distance [km], the elevation profile [m] below.
    """
    results = _as_list(results)
    course = results[0].course
    fig = _figure((10, 6))
    ax, axz = fig.subplots(2, 1, sharex=True, height_ratios=[3, 1])
    colours = ["tab:red", "tab:blue", "tab:green", "tab:purple", "tab:brown"]
    for k, r in enumerate(results):
        p = np.unique(r.power_w)
        what = f"{p[0]:g} W" if p.size == 1 else f"avg {r.avg_power_w:.0f} W"
        _speed(ax, r, colour=colours[k % len(colours)], label=f"{what}: {hms(r.total_time_s)}")
    top = max(float(np.max(r.speed_ms)) for r in results) * 3.6
    ax.set_ylim(0, top * 1.25)  # headroom for the legend above the fastest descent
    ax.legend(title="constant power: finish time", loc="upper center", ncol=len(results), fontsize=9,
              title_fontsize=9)
    ax.set_title(f"Speed for constant powers on {course.name} ({course.length_m / 1000:.1f} km), "
                 f"rider {results[0].rider.name} (report figure 2)")
    _elevation(axz, course)
    axz.set_xlabel("distance [km]")
    return fig


def plot_power_speed(result: Result) -> "Figure":  # noqa: F821
    """Report figure 3: the plan's power and speed with the elevation profile.

    Returns
    -------
    matplotlib.figure.Figure
        Three panels over distance [km]: elevation [m], power [W] (with the
        critical power dashed) and speed [km/h].
    """
    return _report_figure(result, _speed, 3)


def plot_exertion(result: Result) -> "Figure":  # noqa: F821
    """Report figure 4: the plan's power and the exertion over the course.

    Returns
    -------
    matplotlib.figure.Figure
        Three panels over distance [km]: elevation [m], power [W] and
        exertion E [-] at the end of each segment (E = 1 dashed: exhausted).
    """
    return _report_figure(result, _exertion, 4)


def _report_figure(result: Result, bottom, number: int) -> "Figure":  # noqa: F821
    """Elevation, power and the `bottom` panel over distance, titled as the report's figure `number`."""
    fig = _figure((10, 7))
    axz, axp, axb = fig.subplots(3, 1, sharex=True, height_ratios=[1.2, 2, 2])
    _elevation(axz, result.course)
    _power(axp, result)
    bottom(axb, result)
    axb.set_xlabel("distance [km]")
    fig.suptitle(_title(result) + f" (report figure {number})", fontsize=10)
    return fig


# -- ours ---------------------------------------------------------------------
def plot_side_by_side(results) -> "Figure":  # noqa: F821
    """Plans in columns (e.g. heuristic and NLP), rows with shared axes.

    Parameters
    ----------
    results : dict of Result or sequence of Result
        Plans on one course, one column each, in the order given.

    Returns
    -------
    matplotlib.figure.Figure
        Rows: elevation [m], power [W], speed [km/h], exertion [-] over
        distance [km]; every row shares its y axis across the columns.
    """
    results = _as_list(results)
    ncol = len(results)
    fig = _figure((6 * ncol if ncol > 1 else 8, 9))
    axes = fig.subplots(4, ncol, sharex=True, sharey="row", squeeze=False, height_ratios=[1.2, 2, 2, 2])
    for j, r in enumerate(results):
        col = axes[:, j]
        _elevation(col[0], r.course, label=j == 0)
        last = j == ncol - 1  # the CP and E = 1 labels go right of the last column only
        _power(col[1], r, cp_label=last)
        _speed(col[2], r)
        _exertion(col[3], r, limit_label=last)
        col[0].set_title(f"{_label(r)}\navg {r.avg_power_w:.0f} W, final E {r.final_exertion:.3f}, "
                         f"solved in {r.wall_time_s:.2f} s", fontsize=10)
        col[3].set_xlabel("distance [km]")
        if j > 0:
            for ax in col:
                ax.set_ylabel("")
    # sharey: the limits of the last column drawn win; make them hold every column
    top = max(max(float(np.max(r.power_w)), r.rider.cp_w) for r in results)
    axes[1, 0].set_ylim(0, top * 1.15 + 1)
    vmax = max(float(np.max(r.speed_ms)) for r in results) * 3.6
    axes[2, 0].set_ylim(0, vmax * 1.05)
    course = results[0].course
    fig.suptitle(f"{' vs '.join(_label(r).split(':')[0] for r in results)} on {course.name} "
                 f"({course.length_m / 1000:.1f} km), rider {results[0].rider.name}", fontsize=11)
    return fig


def plot_elevation_power(result: Result) -> "Figure":  # noqa: F821
    """The elevation profile filled in the colour of the planned power.

    The colour scale is diverging and centred on the critical power: red
    where the plan spends anaerobic capacity (P > CP), blue where it
    recovers (P < CP), white at CP.

    Returns
    -------
    matplotlib.figure.Figure
        Elevation [m] against distance [km], a colour bar of power [W].
    """
    matplotlib_home()
    from matplotlib.collections import PolyCollection
    from matplotlib.colors import TwoSlopeNorm

    course = result.course
    km, z = _km(course), course.z_m
    base = z.min() - 0.05 * max(np.ptp(z), 1.0)
    quads = np.stack([np.column_stack([km[:-1], np.full(len(km) - 1, base)]),
                      np.column_stack([km[:-1], z[:-1]]),
                      np.column_stack([km[1:], z[1:]]),
                      np.column_stack([km[1:], np.full(len(km) - 1, base)])], axis=1)
    cp = result.rider.cp_w
    p = result.power_w
    # at least CP -+ 25 %, so that a nearly constant plan is drawn white, not as noise on a 1 W scale
    norm = TwoSlopeNorm(vcenter=cp, vmin=min(float(p.min()), 0.75 * cp), vmax=max(float(p.max()), 1.25 * cp))
    fig = _figure((10, 4.2))
    ax = fig.subplots()
    poly = PolyCollection(quads, array=p, cmap="RdBu_r", norm=norm, edgecolors="face", linewidths=0.3)
    ax.add_collection(poly)
    ax.plot(km, z, color="0.15", lw=0.8)
    ax.set_xlim(km[0], km[-1])
    ax.set_ylim(base, z.max() + 0.1 * max(np.ptp(z), 1.0))
    ax.set_xlabel("distance [km]")
    ax.set_ylabel("elevation [m]")
    ax.grid(True, alpha=0.3)
    bar = fig.colorbar(poly, ax=ax, pad=0.01)
    bar.set_label(f"planned power [W] (white: critical power {cp:g} W)")
    ax.set_title(_title(result), fontsize=10)
    return fig


def plot_gain_kept(curve, chosen=None) -> "Figure":  # noqa: F821
    """What holding N targets keeps of the optimum's gain, against N (`pacing.targets.gain_kept_curve`).

    Parameters
    ----------
    curve : pandas.DataFrame
        Rows of ``targets`` and ``kept_pct`` (and ``held_gain_s``,
        ``optimum_gain_s``).
    chosen : pacing.targets.RideablePlan, optional
        The plan in hand, marked on the figure.

    Returns
    -------
    matplotlib.figure.Figure
        Gain kept [% of the optimum's gain over constant critical power]
        against the number of targets (log scale).
    """
    fig = _figure((7, 4))
    ax = fig.subplots()
    ax.plot(curve["targets"], curve["kept_pct"], "o-", color="tab:blue", label="targets fitted to the optimum")
    if chosen is not None:
        ax.plot([len(chosen.table)], [chosen.kept["kept_pct"]], "s", color="tab:red", ms=8,
                label=f"this plan ({chosen.table.attrs['by']}, {len(chosen.table)} targets)")
    ax.axhline(100.0, color="0.4", lw=0.8, ls="--")
    ax.set_xscale("log")
    ax.set_xticks(list(curve["targets"]), [str(int(n)) for n in curve["targets"]])
    ax.minorticks_off()
    ax.set_xlabel("number of targets held")
    ax.set_ylabel("gain kept [% of the optimum's]")
    full = float(curve["optimum_gain_s"].iloc[0]) if len(curve) else float("nan")
    ax.set_title(f"holding targets: what is kept of the optimum's {full:.0f} s over constant critical power",
                 fontsize=9)
    ax.set_ylim(min(0.0, float(curve["kept_pct"].min()) - 5) if len(curve) else 0, 105)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    return fig


# -- rides: profile, replay, review ---------------------------------------------
def plot_profile(profile) -> "Figure":  # noqa: F821
    """The MMP of the rides (log duration), the three-parameter curve with the band of its
    leave-one-effort-out refits, the contacts, and W'bal's two-parameter curve over its range."""
    from .profile import _cp2_curve, cp3_power

    fig = _figure((8.0, 4.8))
    ax = fig.add_subplot()
    mmp = profile.mmp
    d = np.geomspace(max(1.0, mmp.duration_s.min()), mmp.duration_s.max(), 300)
    ax.plot(mmp.duration_s, mmp.power_w, "o", ms=3, color="0.35", label="mean-maximal power of the rides")
    f = profile.cp3
    if f.refits:
        curves = np.array([cp3_power(d, *r) for r in f.refits])
        ax.fill_between(d, curves.min(axis=0), curves.max(axis=0), color="tab:blue", alpha=0.2, lw=0,
                        label="refits with one effort left out")
    p0, a, pm = f.values
    ax.plot(d, cp3_power(d, *f.values), color="tab:blue", lw=1.6,
            label=f"3-parameter: P0 {p0:.0f} W, A {a / 1000:.1f} kJ, Pm {pm:.0f} W")
    touch = mmp[mmp.duration_s.isin(f.contacts)]
    ax.plot(touch.duration_s, touch.power_w, "o", ms=7, mfc="none", mec="tab:red", mew=1.4,
            label="all-out efforts the curve touches")
    if profile.cp2 is not None:
        c = profile.cp2
        d2 = np.geomspace(c.durations[0], c.durations[-1], 100)
        ax.plot(d2, _cp2_curve(d2, *c.values), "--", color="tab:orange", lw=1.4,
                label=f"W'bal 2-parameter: CP {c.values[0]:.0f} W, W' {c.values[1] / 1000:.1f} kJ")
    ax.axhline(p0, color="tab:blue", ls=":", lw=0.8)
    ax.set_xscale("log")
    ticks = [t for t in (5, 10, 30, 60, 120, 300, 600, 1200, 3600, 7200) if d[0] <= t <= d[-1]]
    ax.set_xticks(ticks, [f"{t} s" if t < 60 else f"{t // 60} min" for t in ticks])
    ax.set_xlabel("duration")
    ax.set_ylabel("power [W]")
    ax.set_title(f"Rider profile from {', '.join(profile.rides)}", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    return fig


def plot_review(review, elevation=None) -> "Figure":  # noqa: F821
    """A ride against its plan: planned and ridden power per section, the time gained or lost per section
    and in total, and the exertion along the ride beside the plan's (`pacing.review`)."""
    table, along = review.table, review.along
    edges = np.append(table.start_km.to_numpy(), table.end_km.iloc[-1])
    fig = _figure((9.0, 7.2))
    ax_p, ax_t, ax_e = fig.subplots(3, 1, sharex=True, height_ratios=(1.2, 1.0, 1.0))
    ax_p.stairs(table.planned_power_w, edges, color="tab:blue", lw=1.4, baseline=None, label="planned")
    ax_p.stairs(table.ridden_power_w, edges, color="tab:orange", lw=1.4, baseline=None, label="ridden")
    ax_p.set_ylabel("power [W]")
    ax_p.set_ylim(0, 1.15 * max(table.planned_power_w.max(), table.ridden_power_w.max()) + 1)
    ax_p.grid(True, alpha=0.3)
    ax_p.legend(fontsize=8, loc="upper right")
    ax_p.set_title(f"{review.ride} against {review.plan}: where was time lost?", fontsize=10)
    mid = 0.5 * (edges[1:] + edges[:-1])
    colours = np.where(table.gained_s >= 0, "tab:green", "tab:red")
    ax_t.bar(mid, table.gained_s, width=0.9 * np.diff(edges), color=colours, alpha=0.75)
    ax_t.axhline(0, color="k", lw=0.6)
    ax_t.set_ylabel("gained per\nsection [s]")
    ax_t.grid(True, alpha=0.3)
    cum = ax_t.twinx()
    cum.plot(edges, np.concatenate([[0.0], table.cumulative_gained_s]), color="0.2", lw=1.2)
    cum.set_ylabel("gained in\ntotal [s]")
    for r in review.losses().itertuples():
        ax_t.annotate(f"{-r.gained_s:.0f} s", xy=(0.5 * (r.start_km + r.end_km), r.gained_s), ha="center",
                      va="top", fontsize=7, color="tab:red")
    ax_e.plot(along.km, along.exertion, color="tab:orange", lw=1.0, label=f"ridden ({review.fatigue})")
    ax_e.plot(edges, np.concatenate([[0.0], table.planned_exertion_end]), "o-", color="tab:blue", ms=3, lw=1.0,
              label="planned (section ends)")
    ax_e.axhline(1.0, color="tab:red", ls="--", lw=0.8)
    ax_e.set_ylabel("exertion E [-]")
    ax_e.set_xlabel("distance [km]")
    ax_e.set_ylim(-0.03, max(1.18, float(along.exertion.max()) * 1.05))
    ax_e.grid(True, alpha=0.3)
    ax_e.legend(fontsize=8, loc="upper left")
    ax_e.set_xlim(edges[0], edges[-1])
    return fig


def plot_replay(replay) -> "Figure":  # noqa: F821
    """A replayed ride: recorded and predicted speed per km, and the per-km error (`pacing.replay`)."""
    km = replay.km
    edges = np.append(km.start_km.to_numpy(), km.end_km.iloc[-1])
    fig = _figure((9.0, 5.6))
    ax_v, ax_e = fig.subplots(2, 1, sharex=True)
    ax_v.stairs(km.recorded_speed_kmh, edges, color="0.3", lw=1.4, baseline=None, label="recorded")
    ax_v.stairs(km.predicted_speed_kmh, edges, color="tab:blue", lw=1.4, baseline=None,
                label=f"predicted ({replay.model}, rider {replay.rider})")
    ax_v.set_ylabel("speed [km/h]")
    ax_v.set_ylim(0, None)
    ax_v.grid(True, alpha=0.3)
    ax_v.legend(fontsize=8)
    ax_v.set_title(f"Replay of {Path(replay.name).name}: {replay.error_pct:+.1f} % in total, per-km mean absolute error "
                   f"{replay.km_mae_pct:.1f} %", fontsize=10)
    mid = 0.5 * (edges[1:] + edges[:-1])
    ax_e.bar(mid, km.error_pct, width=0.9 * np.diff(edges),
             color=np.where(km.error_pct < 0, "tab:blue", "tab:orange"), alpha=0.75)
    ax_e.axhline(0, color="k", lw=0.6)
    ax_e.set_ylabel("time error [%]\n(- : model too fast)")
    ax_e.set_xlabel("distance along the ride [km]")
    ax_e.grid(True, alpha=0.3)
    ax_e.set_xlim(edges[0], edges[-1])
    return fig


# -- writing ------------------------------------------------------------------
def figure_bytes(fig, fmt: str = "png") -> bytes:
    """Render `fig` to PNG or SVG bytes (nothing touches the disk)."""
    if fmt not in ("png", "svg"):
        raise ValueError(f"unknown figure format {fmt!r}; expected 'png' or 'svg'")
    buf = io.BytesIO()
    metadata = {"Software": None} if fmt == "png" else {"Date": None}
    fig.savefig(buf, format=fmt, dpi=DPI, metadata=metadata)
    return buf.getvalue()


def save_figure(fig, path: str | Path, svg: bool = False) -> list[Path]:
    """Write `fig` to ``path`` (``.png``) and, with `svg`, beside it as ``.svg``; atomically."""
    from .output import write_bytes_atomic

    path = Path(path).with_suffix(".png")
    written = [write_bytes_atomic(path, figure_bytes(fig, "png"))]
    if svg:
        written.append(write_bytes_atomic(path.with_suffix(".svg"), figure_bytes(fig, "svg")))
    return written


def save_figures(results: dict, out_dir: str | Path, svg: bool = False,
                 constant_powers: list[float] | None = None) -> list[Path]:
    """Write every figure of `results` into `out_dir`; return the paths written.

    Parameters
    ----------
    results : dict of str to Result
        Plans on one course, by name (``{"constant": ..., "heuristic": ...,
        "nlp": ...}``, or just the one a ``pacing solve`` made).
    out_dir : str or Path
        Created if needed.  Every file is rendered to memory first and then
        written atomically (`pacing.output.write_bytes_atomic`).
    svg : bool
        Also write each figure as SVG.
    constant_powers : list of float, optional
        Powers [W] of figure 2; default `constant_powers_w` of the rider.

    Files
    -----
    ``fig2_speed_constant_power``
        Figure 2 for the course and rider of the first result.
    ``fig3_power_speed_<name>``, ``fig4_exertion_<name>``, ``elevation_power_<name>``
        For every result.
    ``heuristic_vs_nlp``
        When `results` has both ``"heuristic"`` and ``"nlp"``.
    """
    from .simulate import simulate

    if not results:
        raise ValueError("save_figures needs at least one result")
    out_dir = Path(out_dir)
    first = next(iter(results.values()))
    powers = constant_powers_w(first.rider) if constant_powers is None else list(constant_powers)
    jobs = [("fig2_speed_constant_power",
             lambda: plot_constant_speeds([simulate(first.course, first.rider, p) for p in powers]))]
    for name, r in results.items():
        jobs += [(f"fig3_power_speed_{name}", lambda r=r: plot_power_speed(r)),
                 (f"fig4_exertion_{name}", lambda r=r: plot_exertion(r)),
                 (f"elevation_power_{name}", lambda r=r: plot_elevation_power(r))]
    if "heuristic" in results and "nlp" in results:
        jobs.append(("heuristic_vs_nlp",
                     lambda: plot_side_by_side({"heuristic": results["heuristic"], "nlp": results["nlp"]})))
    written: list[Path] = []
    for stem, make in jobs:
        written += save_figure(make(), out_dir / f"{stem}.png", svg=svg)
    return written


def _as_list(results) -> list[Result]:
    if isinstance(results, Result):
        return [results]
    if isinstance(results, dict):
        results = list(results.values())
    results = list(results)
    if not results:
        raise ValueError("nothing to plot: no results")
    return results
