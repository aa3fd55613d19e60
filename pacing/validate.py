"""The one check of user numbers: finite, the right type, inside physical bounds.

Every number a user gives (an option, a rider field, a model field, a
value in a file) goes through `check_number` or, for per-segment arrays,
`check_array`; both raise `pacing.InputError` with one line that names the
value and what is wrong.
"""
from __future__ import annotations

import math

import numpy as np

from .errors import InputError


def _bound_text(low, high, low_open, high_open) -> str:
    if low is not None and high is not None:
        return f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    if low is not None:
        return f"{'>' if low_open else '>='} {low:g}"
    return f"{'<' if high_open else '<='} {high:g}"


def check_number(value, name: str, *, low: float | None = None, high: float | None = None,
                 low_open: bool = False, high_open: bool = False, integer: bool = False,
                 unit: str = "") -> float | int:
    """`value` as a float (or int), or an `InputError` naming `name`.

    Parameters
    ----------
    value : object
        What the user gave; bool and non-numbers are refused, as are NaN
        and infinities.
    name : str
        How the message calls it (``"--tol"``, ``"rider 'x': mass_kg"``).
    low, high : float, optional
        Bounds; open (strict) with `low_open` / `high_open`.
    integer : bool
        Require an integer (a float with an integral value is accepted).
    unit : str
        Shown after the bounds in the message.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        kind = "an integer" if integer else "a number"
        raise InputError(f"{name} must be {kind}, got {value!r}")
    if not math.isfinite(float(value)):
        raise InputError(f"{name} must be a finite number, got {value!r}")
    if integer:
        if float(value) != int(value):
            raise InputError(f"{name} must be an integer, got {value!r}")
        out: float | int = int(value)
    else:
        out = float(value)
    below = low is not None and (out <= low if low_open else out < low)
    above = high is not None and (out >= high if high_open else out > high)
    if below or above:
        suffix = f" {unit}" if unit and unit != "-" else ""
        raise InputError(f"{name} must be {_bound_text(low, high, low_open, high_open)}{suffix}, got {value!r}")
    return out


def check_array(values, name: str, *, low: float | None = None, high: float | None = None,
                low_open: bool = False, high_open: bool = False, item: str = "segment") -> np.ndarray:
    """A float array whose every element is finite and inside the bounds.

    The message names the first bad element by its 1-based position
    (``"segment 17: power_w must be >= 0, got -3.0"``).
    """
    a = np.asarray(values, dtype=float)
    bad = ~np.isfinite(a)
    with np.errstate(invalid="ignore"):
        if low is not None:
            bad |= (a <= low) if low_open else (a < low)
        if high is not None:
            bad |= (a >= high) if high_open else (a > high)
    if bad.any():
        i = int(np.argmax(bad.ravel()))
        value = float(a.ravel()[i])
        what = "a finite number" if not math.isfinite(value) else _bound_text(low, high, low_open, high_open)
        raise InputError(f"{item} {i + 1}: {name} must be {what}, got {value!r}")
    return a
