"""Solvers: every method is a module with ``solve(course, rider, options, model) -> Result``.

`METHODS` lists them and `OPTIONS` their option types; `pacing.solve`
(`pacing.run.solve`) is the one entry point that dispatches by name, and
an unknown name fails loudly.
"""
from __future__ import annotations

from importlib import import_module

from ..errors import InputError
from .options import ConstantOptions, ExactOptions, HeuristicOptions, NLPOptions

#: The methods, in the order `pacing.compare` runs them.
METHODS = ("constant", "heuristic", "exact", "nlp")
#: The option type of each method.
OPTIONS = {"constant": ConstantOptions, "heuristic": HeuristicOptions, "nlp": NLPOptions, "exact": ExactOptions}


#: Methods that cover the report's model only (`pacing.model.Model.is_report`).
REPORT_ONLY = ("exact",)


def methods_for(model=None) -> tuple[str, ...]:
    """The methods that cover `model` (None: the report's), in the order of `METHODS`."""
    report = model is None or model.is_report
    return tuple(m for m in METHODS if report or m not in REPORT_ONLY)


def check_method(method) -> str:
    """`method`, or an `InputError` naming the known ones."""
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    return method


def method_module(method: str):
    """The module that implements `method`."""
    return import_module(f"{__name__}.{check_method(method)}")


def method_options(method: str, options=None, **values):
    """The option instance of `method` from an instance, a mapping or keywords (unknown keys refused)."""
    return OPTIONS[check_method(method)].make(options, **values)


__all__ = ["METHODS", "OPTIONS", "REPORT_ONLY", "methods_for", "ConstantOptions", "ExactOptions", "HeuristicOptions", "NLPOptions", "check_method",
           "method_module", "method_options"]
