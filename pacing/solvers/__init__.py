"""Solvers: every one is ``solve(course, rider, **options) -> Result``.

`solve` dispatches by name; an unknown name fails loudly.
"""
from __future__ import annotations

from importlib import import_module

from ..errors import InputError

METHODS = ("constant", "heuristic", "nlp")


def solve(course, rider, method: str = "nlp", **options):
    """Solve `course` for `rider` with the solver called `method`."""
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    module = import_module(f"{__name__}.{method}")
    return module.solve(course, rider, **options)
