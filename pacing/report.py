"""The 2009 report's problem: its course (our proxy), its rider and its published numbers.

References
----------
.. [1] ECMI Modelling Week 2009, group 10, "How to finish a cycling race in
   shortest possible time?", sections 3 and 6.
"""
from __future__ import annotations

from importlib import resources

import pandas as pd

from .result import hms

#: The report's constant-power finish times on its own course (section 3): power [W] -> time [s].
CONSTANT_TIMES_S = {550: 4745, 435: 5350, 300: 6590}
#: The report's results (sections 3 and 6): method -> (time [s], average power [W], final exertion or None).
RESULTS = {"constant": (5350, 435.0, None), "heuristic": (5285, 415.0, 0.9687)}
#: The bundled course files (package data; ``tracks/`` links to them).
DATA = resources.files("pacing") / "data"
PROXY_FILE = "ecmi2009-proxy.csv"


def data_path(name: str):
    """A context manager giving the path of a bundled data file (works from an installed wheel)."""
    return resources.as_file(DATA / name)


def proxy_course():
    """The proxy of the report's course (``tracks/README.md`` says how it is made)."""
    from .io import read_course

    with data_path(PROXY_FILE) as path:
        return read_course(path)


def constant_table(course, rider) -> pd.DataFrame:
    """Our constant-power times beside the report's section-3 times."""
    from .simulate import simulate

    rows = []
    for power_w, ref in CONSTANT_TIMES_S.items():
        t = simulate(course, rider, power_w).total_time_s
        rows.append({"power_w": power_w, "total_time_s": t, "time_hms": hms(t), "report_time_s": ref,
                     "report_hms": hms(ref), "diff_s": t - ref})
    return pd.DataFrame(rows)
