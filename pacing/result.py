"""The one result type every solver and `simulate` return (scipy style)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .course import Course
from .rider import Rider


def hms(seconds: float) -> str:
    """``h:mm:ss`` of a duration [s], rounded to the second."""
    s = int(round(float(seconds)))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


@dataclass(eq=False)
class Result:
    """A power plan on a course and what it gives.

    Attributes
    ----------
    course, rider : Course, Rider
    method : str
        ``"simulate"``, ``"constant"``, ``"heuristic"`` or ``"nlp"``.
    power_w, speed_ms, time_s, exertion : numpy.ndarray
        Per segment: power [W], speed [m/s], time [s], exertion after the
        segment [-].
    success : bool
        True only for a feasible plan the solver vouches for.
    status : int
        0 success; solver specific otherwise (IPOPT's return status for NLP).
    message : str
    nit : int
        Iterations (IPOPT iterations, heuristic steps).
    wall_time_s : float
    extras : dict
        Solver extras: ``certified_global``, ``sensitivities``, settings.
    series : dict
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
    extras: dict = field(default_factory=dict)
    series: dict = field(default_factory=dict)

    @property
    def total_time_s(self) -> float:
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

    def summary(self) -> dict:
        """Plain-type summary (the CLI's ``--json``)."""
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
            "time_s": self.total_time_s,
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
        for key, value in self.extras.items():
            out[key] = value
        return out

    def to_frame(self) -> pd.DataFrame:
        """One row per segment."""
        c = self.course
        return pd.DataFrame({
            "segment": np.arange(1, c.n_segments + 1),
            "start_m": c.start_m,
            "distance_m": c.distance_m,
            "elevation_m": c.z_m[:-1],
            "slope": c.slope,
            "power_w": self.power_w,
            "speed_ms": self.speed_ms,
            "time_s": self.time_s,
            "elapsed_s": np.cumsum(self.time_s),
            "exertion": self.exertion,
            **{key: np.asarray(value) for key, value in self.series.items()},
        })
