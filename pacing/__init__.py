"""pacing: how to spread power over a known course to finish in the shortest time.

Data flows one way::

    file --io--> Course --+--> solve(method, model) --> Result --> plots, tables, plan
                 Rider ---+

The library layer (`pacing.run`) is what the CLI, batch and the web page
call; everything they do is available here::

    import pacing
    course = pacing.read_course("tracks/ecmi2009-proxy.csv")
    rider = pacing.get_preset("ecmi2009")
    best = pacing.solve(course, rider, "nlp", model=pacing.Model.realistic(wind_speed_ms=4, wind_from_deg=270))
    print(pacing.compare(course, rider))
    sweep = pacing.ExactSolver(course)       # the report's model: certified, warm along a sweep
    plans = [sweep.resolve(rider.replace(cp_w=cp)) for cp in range(400, 451, 5)]

References
----------
.. [1] ECMI Modelling Week 2009, group 10, "How to finish a cycling race in
   shortest possible time?", Wroclaw.
"""
from .course import Course
from .errors import InputError, PacingError, SolveError
from .io import read_course
from .model import Model, make_model
from .plan import power_plan
from .plots import save_figures
from .result import Result
from .rider import PRESETS, Rider, get_preset, load_rider, resolve_rider
from .run import baseline, compare, gain, solve
from .simulate import simulate
from .solvers.exact import ExactSolver

__version__ = "0.2.0"

__all__ = [
    "Course", "InputError", "PacingError", "SolveError", "read_course", "Model", "make_model", "power_plan",
    "save_figures", "Result", "PRESETS", "Rider", "get_preset", "load_rider", "resolve_rider", "baseline",
    "compare", "gain", "solve", "simulate", "ExactSolver", "__version__",
]
