"""The one result type every solver and `simulate` return (scipy style).

A `Result` is a value: frozen, its arrays read-only; a changed copy is
made with `Result.replace`.  ``status`` means what `STATUS` says for its
method; 0 is success for every method.
"""
from __future__ import annotations

import dataclasses
import types
from dataclasses import dataclass, field

import numpy as np

from .course import Course
from .rider import Rider

#: What ``status`` means, per method (0 is always success).
STATUS = {
    "simulate": {0: "simulated"},
    "constant": {0: "the constant power holds", 1: "the constant power exhausts the rider"},
    "heuristic": {0: "the best loop's plan, re-checked by simulate",
                  1: "the re-check by simulate failed",
                  2: "the initial plan already exhausts the rider",
                  3: "the plan (made on the report's model) exhausts the rider under this model"},
    "nlp": {0: "IPOPT converged and simulate re-checked the plan",
            1: "IPOPT did not converge (its status is extras['ipopt_status'])",
            2: "IPOPT converged, but the re-check by simulate failed"},
    "exact": {0: "certified optimum: duality gap below 1e-9 and the plan re-checked by simulate",
              1: "the dual dynamic programme did not converge (Newton iteration limit, extras['arcs'])",
              2: "the plan failed the re-check by simulate",
              3: "the duality gap (extras['duality_gap']) is above 1e-9: not certified"},
}

#: Keys `Result.summary` computes itself; extras cannot overwrite them.
CORE_KEYS = ("method", "success", "status", "message", "iterations", "wall_time_s", "course", "rider", "model",
             "total_time_s", "time_hms", "distance_m", "avg_speed_kmh", "max_speed_kmh", "avg_power_w",
             "final_exertion", "max_exertion", "segments", "course_cleaning")


def hms(seconds: float) -> str:
    """``h:mm:ss`` of a duration [s], rounded to the second."""
    s = int(round(float(seconds)))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def _frozen_array(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Result:
    """A power plan on a course and what it gives.

    Attributes
    ----------
    course, rider : Course, Rider
    power_w, speed_ms, time_s, exertion : numpy.ndarray
        Per segment: power [W], mean speed [m/s], time [s], exertion after
        the segment [-] (read-only).
    method : str
        ``"simulate"``, ``"constant"``, ``"heuristic"``, ``"nlp"``, ...
    success : bool
        True only for a feasible plan the solver vouches for.
    status : int
        0 success; otherwise what `STATUS` says for the method.
    message : str
    nit : int
        Iterations (IPOPT iterations, heuristic steps).
    wall_time_s : float
    model : pacing.model.Model or None
        The physics the arrays were computed with (None: the report's).
    extras : mapping
        Solver extras: ``certified_global``, ``sensitivities``, settings
        (read-only; no key of `CORE_KEYS`).
    series : mapping
        Further per-segment arrays of an extended model (end speed, brake
        force, air density, headwind, speed limit), columns of `to_frame`.
    """

    course: Course
    rider: Rider
    power_w: np.ndarray
    speed_ms: np.ndarray
    time_s: np.ndarray
    exertion: np.ndarray
    method: str = "simulate"
    success: bool = True
    status: int = 0
    message: str = "simulated"
    nit: int = 0
    wall_time_s: float = 0.0
    model: object = None
    extras: dict = field(default_factory=dict)
    series: dict = field(default_factory=dict)

    def __post_init__(self):
        for key in ("power_w", "speed_ms", "time_s", "exertion"):
            object.__setattr__(self, key, _frozen_array(getattr(self, key)))
        clash = sorted(set(self.extras) & set(CORE_KEYS))
        if clash:
            raise ValueError(f"Result extras may not use the summary's own keys: {', '.join(clash)}")
        object.__setattr__(self, "extras", types.MappingProxyType(dict(self.extras)))
        object.__setattr__(self, "series", types.MappingProxyType(
            {k: _frozen_array(v) for k, v in self.series.items()}))

    def __reduce__(self):  # picklable, although extras and series are read-only views
        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        values["extras"], values["series"] = dict(self.extras), dict(self.series)
        return (_rebuild, (values,))

    def replace(self, **changes) -> "Result":
        """A copy with some fields changed; ``extras`` given here are merged into the old ones."""
        if "extras" in changes:
            changes["extras"] = {**self.extras, **changes["extras"]}
        return dataclasses.replace(self, **changes)

    @property
    def total_time_s(self) -> float:
        """Finish time [s], the sum of the segment times."""
        return float(np.sum(self.time_s))

    @property
    def final_exertion(self) -> float:
        return float(self.exertion[-1])

    @property
    def max_exertion(self) -> float:
        return float(np.max(self.exertion))

    @property
    def avg_power_w(self) -> float:
        """Time-weighted average power [W]."""
        return float(np.sum(self.power_w * self.time_s) / self.total_time_s)

    @property
    def model_name(self) -> str:
        return "report" if self.model is None else self.model.name

    def summary(self) -> dict:
        """Plain-type summary (the CLI's ``--json``): `CORE_KEYS`, then the extras."""
        dist = self.course.length_m
        out = {
            "method": self.method,
            "success": bool(self.success),
            "status": int(self.status),
            "message": self.message,
            "iterations": int(self.nit),
            "wall_time_s": float(self.wall_time_s),
            "course": self.course.name,
            "rider": self.rider.name,
            "model": self.model_name,
            "total_time_s": self.total_time_s,
            "time_hms": hms(self.total_time_s),
            "distance_m": dist,
            "avg_speed_kmh": dist / self.total_time_s * 3.6,
            "max_speed_kmh": float(np.max(self.speed_ms)) * 3.6,
            "avg_power_w": self.avg_power_w,
            "final_exertion": self.final_exertion,
            "max_exertion": self.max_exertion,
            "segments": int(self.course.n_segments),
        }
        if "cleaning" in self.course.meta:  # what pacing.cleaning did to a GPS (or cleaned CSV) course
            out["course_cleaning"] = self.course.meta["cleaning"]
        out.update(self.extras)
        return out

    def to_frame(self) -> pd.DataFrame:
        """One row per segment."""
        import pandas as pd  # on demand: a solve that writes no table need not import it

        c = self.course
        return pd.DataFrame({
            "segment": np.arange(1, c.n_segments + 1),
            "start_m": c.start_m,
            "distance_m": c.distance_m,
            "elevation_m": c.z_m[:-1],
            "grade": c.grade,
            "power_w": self.power_w,
            "speed_ms": self.speed_ms,
            "time_s": self.time_s,
            "elapsed_s": np.cumsum(self.time_s),
            "exertion": self.exertion,
            **{key: np.asarray(value) for key, value in self.series.items()},
        })


def _rebuild(values: dict) -> Result:
    return Result(**values)
