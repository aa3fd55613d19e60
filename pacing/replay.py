"""Replay a recorded ride: predict it from its own power and compare with the record.

`replay` cuts the ride into moving pieces (`pacing.pieces`: stops, pauses
and gaps cut out, barometric steps at stops taken out), rides each piece's
course with the power the rider recorded on each of its segments
(`pacing.simulate.simulate`, under any `pacing.model.Model`), starting from
the speed the rider had there and, where the rider stood after it,
braking to the speed recorded at its end (the model's ``finish_speed_ms``:
a rider coasting up to traffic lights brakes, which the power does not
show), and compares the predicted with the
recorded moving time, per segment, per kilometre and in total.

Where the model cannot carry the rider over a segment (the steady model
at 0 W on a grade it has no speed for; the inertia step when the speed
would reach zero inside a segment), that segment is left out of the
comparison, counted and named, and the piece restarts after it from the
recorded speed: a replay never stops at the first segment a model cannot
ride, and never hides one.

The error is ``100 (predicted - recorded) / recorded`` [%]: negative when
the model is too fast.  ``km_mae_pct`` is the mean absolute error of the
per-kilometre times, which a total can hide (errors of opposite sign on
climbs and descents cancel in the total).

References
----------
.. [1] J. C. Martin et al., "Validation of a mathematical model for road
   cycling power", J. Appl. Biomech. 14, 276-291, 1998.
.. [2] T. Dahmen, R. Byshko, D. Saupe, M. Roeder and S. Mantler,
   "Validation of a model and a simulator for road cycling on real
   tracks", Sports Engineering 14, 95-110, 2011.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .course import Course
from .errors import InputError
from .model import MIN_FINISH_SPEED_MS
from .pieces import PieceOptions, RidePieces, cut_ride

#: Columns of `Replay.segments`.
SEGMENT_COLUMNS = ["piece", "start_m", "end_m", "distance_m", "grade", "power_w", "recorded_time_s",
                   "predicted_time_s", "recorded_speed_kmh", "predicted_speed_kmh", "compared", "left_out"]
#: Columns of `Replay.km`.
KM_COLUMNS = ["km", "start_km", "end_km", "distance_m", "power_w", "recorded_time_s", "predicted_time_s",
              "recorded_speed_kmh", "predicted_speed_kmh", "error_pct"]


@dataclass(frozen=True, eq=False)
class Replay:
    """A ride predicted from its own power, against the record.

    Attributes
    ----------
    name, rider, model : str
        The ride, the rider's name and the model's name.
    segments : pandas.DataFrame
        One row per segment of every piece, `SEGMENT_COLUMNS`; ``start_m``
        and ``end_m`` are distances along the recorded path [m];
        ``compared`` is False where the model could not ride the segment
        (``left_out`` says why).
    km : pandas.DataFrame
        The compared segments per kilometre of the ride, `KM_COLUMNS`.
    pieces : RidePieces
        The pieces and what was cut.
    notes : tuple of str
    """

    name: str
    rider: str
    model: str
    segments: pd.DataFrame
    km: pd.DataFrame
    pieces: RidePieces
    notes: tuple = field(default=())

    @property
    def compared(self) -> pd.DataFrame:
        return self.segments[self.segments["compared"]]

    @property
    def recorded_time_s(self) -> float:
        """Recorded time over the compared segments [s]."""
        return float(self.compared["recorded_time_s"].sum())

    @property
    def predicted_time_s(self) -> float:
        """Predicted time over the compared segments [s]."""
        return float(self.compared["predicted_time_s"].sum())

    @property
    def error_pct(self) -> float:
        """``100 (predicted - recorded) / recorded`` over the compared segments [%]."""
        return 100.0 * (self.predicted_time_s / self.recorded_time_s - 1.0)

    @property
    def km_mae_pct(self) -> float:
        """Mean absolute error of the per-km times [%]."""
        return float(np.mean(np.abs(self.km["error_pct"]))) if len(self.km) else float("nan")

    def summary(self) -> dict:
        """Plain types, for JSON."""
        left = self.segments[~self.segments["compared"]]
        return {
            "ride": self.name, "rider": self.rider, "model": self.model,
            "recorded_time_s": self.recorded_time_s, "predicted_time_s": self.predicted_time_s,
            "error_pct": self.error_pct, "km_mae_pct": self.km_mae_pct,
            "compared_m": float(self.compared["distance_m"].sum()), "ride_length_m": self.pieces.length_m,
            "ride_duration_s": self.pieces.duration_s, "pieces": len(self.pieces.pieces),
            "cuts": [{"kind": c.kind, "start_m": c.start_m, "end_m": c.end_m, "duration_s": c.duration_s,
                      "elevation_step_m": c.elevation_step_m, "step_removed": c.step_removed}
                     for c in self.pieces.cuts],
            "left_out": [{"start_m": r.start_m, "end_m": r.end_m, "recorded_time_s": r.recorded_time_s,
                          "power_w": r.power_w, "reason": r.left_out} for r in left.itertuples()],
            "notes": list(self.notes),
            "km": self.km.to_dict("records"),
        }


def replay(ride, rider, model=None, *, options: PieceOptions | dict | None = None, course_options=None,
           wind=None, span_m: tuple[float, float] | None = None) -> Replay:
    """Predict a recorded ride from its own power (module doc).

    Parameters
    ----------
    ride : pandas.DataFrame, str, Path or RidePieces
        A ride (`pacing.ride.read_ride`), a ride file, or a ride already cut.
    rider : Rider
    model : Model, optional
        The physics (default: the report's).  With inertia each piece
        starts at its recorded speed.
    options : PieceOptions or mapping, optional
        Where the ride is cut (`pacing.pieces.PieceOptions`).
    course_options : CourseOptions, optional
        How the pieces' courses are cleaned.
    wind : callable, optional
        ``wind(course) -> (speed_ms, from_deg)`` per segment, for a wind
        that depends on the heading (a calibration's); overrides the
        model's wind.
    span_m : (float, float), optional
        Only this part of the ride [m along its path] (a held-out half).

    Returns
    -------
    Replay

    Raises
    ------
    InputError
        A ride without times, positions or power, or without a moving piece.
    """
    from .model import Model

    model = Model() if model is None else model
    pieces = ride if isinstance(ride, RidePieces) else cut_ride(ride, options, course_options, span_m=span_m)
    notes = list(pieces.notes)
    if not model.inertia:
        notes.append("the model has no inertia: each segment is ridden at the steady speed of its power, so coasting "
                     "and short dips of power cost far more time than on a bicycle; --model realistic (or "
                     "--inertia) rides them with momentum")
    elif model.start_speed_ms or model.finish_speed_ms is not None:
        notes.append("the model's start and finish speeds are not used: each piece starts at its recorded speed "
                     "and, where the rider stood after it, brakes to the speed recorded there")
    rider_run = _rider_for(pieces, rider, notes)
    rows = []
    for k, piece in enumerate(pieces.pieces):
        rows += _replay_piece(k + 1, piece, rider_run, model, wind)
    segments = pd.DataFrame(rows, columns=SEGMENT_COLUMNS)
    left = segments[~segments["compared"]]
    if len(left):
        notes.append(f"{len(left)} segments ({left['distance_m'].sum():.0f} m, {left['recorded_time_s'].sum():.0f} s "
                     "recorded) the model cannot ride are left out of the comparison")
    if not segments["compared"].any():
        raise InputError(f"{pieces.name}: the model {model.name!r} cannot ride any segment of this ride")
    return Replay(name=pieces.name, rider=rider.name, model=model.name, segments=segments,
                  km=per_km(segments), pieces=pieces, notes=tuple(notes))


def _rider_for(pieces: RidePieces, rider, notes):
    """The rider, with Pm raised above the ride's highest segment power (the speeds do not depend on it)."""
    top = max(float(np.max(p.power_w)) for p in pieces.pieces)
    if top < rider.pmax_w:
        return rider
    notes.append(f"the ride's highest segment power {top:.0f} W reaches the rider's Pm {rider.pmax_w:g} W: Pm "
                 "raised for the replay (exertion is not compared)")
    return rider.replace(pmax_w=1.05 * top)


def _replay_piece(number, piece, rider, model, wind) -> list[dict]:
    """Rows of one piece: ridden where the model can, left out (and restarted after) where it cannot."""
    n = piece.course.n_segments
    predicted = np.full(n, np.nan)
    reason = [""] * n
    k = 0
    while k < n:
        start = piece.start_speed_ms if k == 0 else piece.speed_at(k)
        done, failure = _ride_from(piece, k, start, rider, model, wind)
        predicted[k:k + len(done)] = done
        k += len(done)
        if failure is not None:
            reason[k] = failure
            k += 1
    course = piece.course
    rec = piece.recorded_time_s
    rows = []
    for i in range(n):
        ok = bool(np.isfinite(predicted[i]))
        rows.append({
            "piece": number, "start_m": piece.point_m[i], "end_m": piece.point_m[i + 1],
            "distance_m": course.distance_m[i], "grade": course.grade[i], "power_w": piece.power_w[i],
            "recorded_time_s": rec[i], "predicted_time_s": predicted[i] if ok else np.nan,
            "recorded_speed_kmh": 3.6 * course.distance_m[i] / rec[i],
            "predicted_speed_kmh": 3.6 * course.distance_m[i] / predicted[i] if ok else np.nan,
            "compared": ok, "left_out": reason[i]})
    return rows


def _ride_from(piece, k, start_speed_ms, rider, model, wind):
    """Segment times from segment k on, up to the first the model cannot ride (and why it cannot)."""
    from .simulate import simulate

    sub = _sub_course(piece.course, k, piece.course.n_segments)
    run_model = _model_for(model, sub, start_speed_ms, wind, piece.finish_speed_ms)
    try:
        return simulate(sub, rider, piece.power_w[k:], model=run_model).time_s, None
    except InputError:
        pass
    # the first segment it cannot ride: the shortest failing prefix (the simulation runs forwards)
    lo, hi = 0, sub.n_segments  # a prefix of lo segments rides, of hi fails
    while hi - lo > 1:
        mid = (lo + hi) // 2
        try:
            simulate(_sub_course(piece.course, k, k + mid), rider, piece.power_w[k:k + mid],
                     model=_model_for(model, _sub_course(piece.course, k, k + mid), start_speed_ms, wind))
            lo = mid
        except InputError:
            hi = mid
    times = np.empty(0)
    if lo:
        prefix = _sub_course(piece.course, k, k + lo)
        times = simulate(prefix, rider, piece.power_w[k:k + lo],
                         model=_model_for(model, prefix, start_speed_ms, wind)).time_s
    return times, _why(piece, k + lo, rider, model)


def _why(piece, i, rider, model) -> str:
    course = piece.course
    what = "inertia: the speed would reach zero inside it" if model.inertia else "no steady speed"
    return f"{what} ({piece.power_w[i]:.0f} W on grade {100 * course.grade[i]:+.1f} %)"


def _sub_course(course: Course, a: int, b: int) -> Course:
    """Segments a..b-1 of `course` as a course of their own."""
    if a == 0 and b == course.n_segments:
        return course
    return Course(course.x_m[a:b + 1], course.y_m[a:b + 1], course.z_m[a:b + 1], name=course.name,
                  grade_method=course.grade_method, meta=course.meta)


def _model_for(model, course, start_speed_ms, wind, finish_speed_ms=None):
    """The model for a stretch of a piece: its recorded start speed, the finish speed of a piece that stops."""
    changes = {}
    if model.inertia:
        changes["start_speed_ms"] = float(min(max(start_speed_ms, 0.0), 30.0))
        changes["finish_speed_ms"] = (None if finish_speed_ms is None else
                                      float(min(max(finish_speed_ms, MIN_FINISH_SPEED_MS), 30.0)))
    if wind is not None:
        speed, direction = wind(course)
        changes.update(wind_speed_ms=tuple(np.asarray(speed, dtype=float)),
                       wind_from_deg=tuple(np.asarray(direction, dtype=float)))
    return model.replace(**changes) if changes else model


# -- per kilometre -------------------------------------------------------------------------
def per_km(segments: pd.DataFrame, step_m: float = 1000.0) -> pd.DataFrame:
    """The compared segments summed per `step_m` of the ride (a segment across an edge is split by distance)."""
    seg = segments[segments["compared"]]
    if seg.empty:
        return pd.DataFrame(columns=KM_COLUMNS)
    lo, hi = seg["start_m"].to_numpy(), seg["end_m"].to_numpy()
    last = int(np.ceil(hi.max() / step_m))
    edges = np.arange(0, last + 1) * step_m
    rows = []
    for j in range(last):
        a, b = edges[j], edges[j + 1]
        share = np.clip((np.minimum(hi, b) - np.maximum(lo, a)) / (hi - lo), 0.0, 1.0)
        if not share.any():
            continue
        dist = float(np.sum(share * seg["distance_m"]))
        rec = float(np.sum(share * seg["recorded_time_s"]))
        pred = float(np.sum(share * seg["predicted_time_s"]))
        work = float(np.sum(share * seg["power_w"] * seg["recorded_time_s"]))
        rows.append({"km": j + 1, "start_km": a / 1000, "end_km": b / 1000, "distance_m": dist,
                     "power_w": work / rec, "recorded_time_s": rec, "predicted_time_s": pred,
                     "recorded_speed_kmh": 3.6 * dist / rec, "predicted_speed_kmh": 3.6 * dist / pred,
                     "error_pct": 100.0 * (pred / rec - 1.0)})
    return pd.DataFrame(rows, columns=KM_COLUMNS)
