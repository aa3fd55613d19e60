"""pacing: how to spread power over a known course to finish in the shortest time.

Data flows one way::

    file --io--> Course --+--> solver (constant | heuristic | nlp) --> Result --> plots, tables, plan
                 Rider ---+

References
----------
.. [1] ECMI Modelling Week 2009, group 10, "How to finish a cycling race in
   shortest possible time?", Wroclaw.
"""
from .course import Course
from .errors import InputError, PacingError, SolveError
from .io import read_course
from .result import Result
from .rider import PRESETS, Rider, get_preset, load_rider
from .simulate import simulate

__version__ = "0.1.0"

__all__ = [
    "Course", "InputError", "PacingError", "SolveError", "read_course", "Result", "PRESETS", "Rider",
    "get_preset", "load_rider", "simulate", "__version__",
]
