"""Error types a user can act on.

`InputError` is bad input (a file, a number, a rider): the CLI prints its
one-line message and exits with status 2.  `SolveError` is a solve that did
not produce a plan (infeasible, not converged): exit status 1.
"""


class PacingError(Exception):
    """Base class of every error the package raises on purpose."""


class InputError(PacingError, ValueError):
    """Bad input: a malformed file, a NaN, an impossible rider or course."""


class SolveError(PacingError, RuntimeError):
    """A solver could not produce a feasible plan."""
